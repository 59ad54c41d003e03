"""A small hand-written BVH file shared by the BVH fuzzer and its regression tests (two joints, four frames)."""

TINY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 4
Frame Time: 0.5
0 0 0  0 0 0  0 0 0
1 2 3  90 0 0  0 90 0
0 0 0  90 90 0  0 0 0
0 0 0  0 90 90  90 0 0
"""
