%YAML:1.Mtype_idL:1ix: !!opencv-
   rows: 3
   cols: 3
   dt: f
   data: [ 458.654, 0., 367.215, 0., 457.296, 248.375, 0.,10., 1. ]
d.
-