%YAML:1.0
Camera.type: "PinHole"
Camera.width: 320
Camera.height: 240
Camera.fps: 30.0
Camera.fx: 190.97
Camera.fy: 190.97
Camera.cx: 159.5
Camera.cy: 119.5
Camera.k1: -0.2
Camera.k2: 0.05
Camera.p1: 8e-4
Camera.p2: -5e-4
Camera.k3: 0.0
