"""Retargeting: another skeleton's motion onto a character, by inverse kinematics in MuJoCo, then clean-up."""
