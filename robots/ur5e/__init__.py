"""UR5e kinematics and dynamics from one DH table, as Pinocchio and MuJoCo models."""
