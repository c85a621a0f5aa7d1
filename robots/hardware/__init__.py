"""The hardware backend: UR5e arms over ur_rtde, their safety envelope, the devices of the cell."""
