"""Small tree files shared by tests."""

#: A two-leaf tree that needs only a chopstick tool: for CLI tests on a test backend.
PRONGS_TREE = """\
bt_cable: 1
name: prongs
root:
  sequence:
    name: Prongs
    children:
      - Open: {angle: 30 deg}
      - Close
"""
