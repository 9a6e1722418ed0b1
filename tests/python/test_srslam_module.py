"""The Python module srslam: System(calib).track(numpy image, t) on a rendered video.

Run by ctest with the system's python3; SRSLAM_BINARY names the srslam executable (to render
the video) and the module is found on PYTHONPATH.
"""
import json
import os
import subprocess
import tempfile
import unittest

import numpy as np

import srslam

FRAMES = 300


def render(folder):
    """A 300-frame rendered loop in a textured room (video.mp4, calib.yaml, groundtruth.txt)."""
    subprocess.run([os.environ["SRSLAM_BINARY"], "simulate", "--scenario", "loop", "--render", "--frames",
                    str(FRAMES), "--seed", "3", "--procedural-textures", "--out", folder],
                   check=True, stdout=subprocess.DEVNULL)


def frames(video, width=640, height=480):
    """The video's frames as read-only uint8 arrays (np.frombuffer over the decoder's bytes)."""
    decoder = subprocess.Popen(["ffmpeg", "-v", "error", "-i", video, "-f", "rawvideo", "-pix_fmt", "gray", "-"],
                               stdout=subprocess.PIPE)
    try:
        while True:
            buf = decoder.stdout.read(width * height)
            if len(buf) < width * height:
                return
            yield np.frombuffer(buf, dtype=np.uint8).reshape(height, width)
    finally:
        decoder.stdout.close()
        decoder.wait()


class ModuleTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.data = os.path.join(cls.tmp.name, "data")
        render(cls.data)
        cls.calib = os.path.join(cls.data, "calib.yaml")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_tracks_read_only_grey_and_bgr_frames(self):
        system = srslam.System(self.calib)
        tracked = 0
        for k, image in enumerate(frames(os.path.join(self.data, "video.mp4"))):
            self.assertFalse(image.flags.writeable)
            if k % 2:  # every other frame as H×W×3 BGR, a strided view of a wider array
                wide = np.repeat(image[:, :, None], 4, axis=2)
                image = wide[:, :, :3]
            r = system.track(image, k / 30.0)
            self.assertEqual(r.T_world_camera.shape, (4, 4))
            if r.tracked:
                self.assertTrue(np.allclose(r.T_world_camera[3], [0, 0, 0, 1]))
                rotation = r.T_world_camera[:3, :3]
                self.assertTrue(np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9))
            tracked += r.tracked
        self.assertEqual(system.frames, FRAMES)
        print(f"python: {tracked} of {FRAMES} frames tracked")
        self.assertGreaterEqual(tracked, int(0.97 * FRAMES))
        system.finish()
        trajectory = system.trajectory()
        self.assertEqual(len(trajectory), FRAMES)
        self.assertEqual(trajectory[-1][1].shape, (4, 4))
        self.assertEqual(system.map_points().shape[1], 3)
        out = os.path.join(self.tmp.name, "out")
        system.save(out)
        with open(os.path.join(out, "summary.json")) as f:
            summary = json.load(f)
        self.assertTrue(summary["completed"])
        self.assertEqual(summary["frames"], FRAMES)
        self.assertEqual(summary["frames_tracked"], tracked)

    def test_refuses_what_it_cannot_track(self):
        system = srslam.System(self.calib)
        with self.assertRaises(ValueError):
            system.track(np.zeros((480, 640), dtype=np.float32), 0.0)
        with self.assertRaises(ValueError):
            system.track(np.zeros((480, 640, 2), dtype=np.uint8), 0.0)
        with self.assertRaisesRegex(srslam.Error, "640×480"):
            system.track(np.zeros((240, 320), dtype=np.uint8), 0.0)
        with self.assertRaisesRegex(srslam.Error, "nothing.yaml"):
            srslam.System(os.path.join(self.tmp.name, "nothing.yaml"))
        self.assertEqual(system.frames, 0)


if __name__ == "__main__":
    unittest.main(verbosity=2)
