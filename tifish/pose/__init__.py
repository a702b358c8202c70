"""2D pose tracks from other trackers (DeepLabCut, SLEAP, tail-angle tables) -> `seq.h5`.

- `tifish.pose.formats`: one reader per format into a `PoseTrack` (keypoints along the spine,
  snout first, in the file's own units), and the writers the validation uses;
- `tifish.pose.repair`: drop keypoints that are unlikely, outside the frame or off the body;
- `tifish.pose.midline`: fit the midline as a smooth curve in space and time (stiff head),
  resample to uniform stations, curvature, snout position and heading;
- `tifish.pose.bouts`: split a recording into swim bouts by tail activity;
- `tifish.pose.convert`: the whole import, with provenance, written atomically.

The body is taken as planar, at a constant depth z = 0, seen from above.
"""
