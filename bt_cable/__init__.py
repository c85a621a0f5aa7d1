"""bt-cable: behaviour trees for chopstick cable parting and transceiver insertion."""

from bt_cable.errors import BtCableError

__all__ = ["BtCableError", "__version__"]
__version__ = "0.1.0"
