%YAML:1.0
---
# fingertrack glove model. Lengths in millimetres (the _mm suffix); the tracker converts to metres.
# Ball p0 sits over the knuckle (MCP joint), p1 over the PIP joint, p2 over the DIP joint and p3
# over the fingertip. Defaults fit a typical adult index finger with 9 mm balls.

# Identifier published with every pose, so that a second glove is an extension.
glove_id: 0
# left or right.
handedness: right
# |p1 - p0|, |p2 - p1|, |p3 - p2|. They must differ by at least 3 mm: the matcher tells the base
# from the tip by these lengths.
link_lengths_mm: [44.0, 26.0, 20.0]
# Diameter of the retroreflective balls.
ball_diameter_mm: 9.0
# Fingertip "hot spot" relative to p3 in the distal frame: x along p2 -> p3, y towards the side
# the finger bends to (the finger pad), z normal to the finger plane.
tip_offset_mm: [4.0, 9.0, 0.0]
