"""docs/nodes.md is what the nodes' tables and the interface files make."""
from support import ROOT
from throw_system.reference import nodes_markdown


def test_the_committed_reference_is_the_tables_and_interfaces_as_they_are():
    assert (ROOT / 'docs' / 'nodes.md').read_text() == nodes_markdown(), \
        'docs/nodes.md is out of date: run make docs'
