"""Exchange with the BehaviorTree.CPP ecosystem: BT.CPP 4 XML both ways, Groot2's live protocol."""

from bt_cable.exchange.export_xml import export_xml, tree_nodes_model
from bt_cable.exchange.import_xml import import_xml, to_yaml, write_trees

__all__ = ["export_xml", "import_xml", "to_yaml", "tree_nodes_model", "write_trees"]
