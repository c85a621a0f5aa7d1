"""The robot abstraction (arms, tools, sensors, clock), UR5e kinematics and drivers."""
