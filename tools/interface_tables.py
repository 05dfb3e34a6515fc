"""The parameter tables of docs/interfaces.md, generated from the nodes' schemas.

    .venv/bin/python tools/interface_tables.py            # rewrite the tables in the doc
    .venv/bin/python tools/interface_tables.py --check    # exit 1 and print the diff if stale

Each node's parameters are described once, in a :class:`testbed_common.parameters.Schema`
(:data:`SCHEMAS`); its table (:meth:`~testbed_common.parameters.Schema.markdown_table`) goes
between the marker lines ``<!-- parameters:<node name> begin -->`` and
``<!-- parameters:<node name> end -->`` of the doc. Only the text between the markers is
rewritten. A schema without its markers in the doc, or markers without a schema, is an error
(exit 2), so a node that gains a schema must gain a section in the doc too. test/
test_docs_tables.py checks that the doc equals what this tool writes.
"""
import argparse
import difflib
import importlib
import os
import re
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(REPO, 'docs', 'interfaces.md')
#: (module, attribute) of every node's schema, in the doc's order.
SCHEMAS = (('attitude_control.controller_params', 'SCHEMA'),
           ('attitude_control.estimation.parameters', 'SCHEMA'),
           ('sim_plant.ros_params', 'SCHEMA'),
           ('testbed_drivers.sabertooth.parameters', 'SCHEMA'),
           ('testbed_drivers.sensor_link.parameters', 'SCHEMA'),
           ('testbed_bringup.nodes.emulated_hardware', 'OWN_SCHEMA'))
BEGIN = '<!-- parameters:{} begin -->'
END = '<!-- parameters:{} end -->'
MARKER = re.compile(r'<!-- parameters:([A-Za-z0-9_]+) (begin|end) -->')


class TableError(ValueError):
    """The doc and the schemas do not fit together (markers missing, doubled, unknown)."""


def schemas():
    """The node schemas of :data:`SCHEMAS`."""
    return [getattr(importlib.import_module(m), a) for m, a in SCHEMAS]


def table(schema):
    """The doc table of ``schema`` (:meth:`~testbed_common.parameters.Schema.markdown_table`)."""
    return schema.markdown_table()


def render(doc, tables):
    """``doc`` with the block between each node's markers replaced by ``tables[node]``;
    TableError if a node's markers are missing or doubled, or the doc has markers of a node
    that has no schema."""
    unknown = sorted({node for node, _kind in MARKER.findall(doc)} - set(tables))
    if unknown:
        raise TableError(f'docs/interfaces.md: parameters:{unknown[0]}: markers of a node with '
                         f'no schema (known: {", ".join(tables)})')
    for node, text in tables.items():
        begin, end = BEGIN.format(node), END.format(node)
        if doc.count(begin) != 1 or doc.count(end) != 1:
            raise TableError(f'docs/interfaces.md: needs exactly one "{begin}" and one "{end}" '
                             f'line (found {doc.count(begin)} and {doc.count(end)}): add a '
                             f'subsection for {node} under "## Parameters"')
        i, j = doc.index(begin) + len(begin), doc.index(end)
        if j < i:
            raise TableError(f'docs/interfaces.md: "{end}" comes before "{begin}"')
        doc = doc[:i] + '\n' + text + '\n' + doc[j:]
    return doc


def generated(doc=None):
    """(the doc as it is, the doc with freshly generated tables)."""
    if doc is None:
        with open(DOC, encoding='utf-8') as f:
            doc = f.read()
    return doc, render(doc, {s.node: table(s) for s in schemas()})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--check', action='store_true',
                    help='do not write: exit 1 and print the diff if the doc is stale')
    args = ap.parse_args(argv)
    try:
        old, new = generated()
    except TableError as exc:
        print(f'interface_tables: {exc}', file=sys.stderr)
        return 2
    if old == new:
        print('docs/interfaces.md: parameter tables up to date')
        return 0
    if args.check:
        sys.stdout.writelines(difflib.unified_diff(
            old.splitlines(True), new.splitlines(True), 'docs/interfaces.md (as it is)',
            'docs/interfaces.md (generated)'))
        print('docs/interfaces.md: parameter tables are stale: run '
              '.venv/bin/python tools/interface_tables.py', file=sys.stderr)
        return 1
    with open(DOC, 'w', encoding='utf-8') as f:
        f.write(new)
    print('docs/interfaces.md: parameter tables rewritten')
    return 0


if __name__ == '__main__':
    sys.exit(main())
