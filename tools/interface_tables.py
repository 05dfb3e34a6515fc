"""The generated tables of docs/interfaces.md: parameters from the nodes' schemas, topics and
services from the topic contract.

    .venv/bin/python tools/interface_tables.py            # rewrite the tables in the doc
    .venv/bin/python tools/interface_tables.py --check    # exit 1 and print the diff if stale

Each table goes between two marker lines of the doc, ``<!-- <key> begin -->`` and
``<!-- <key> end -->``; only the text between them is rewritten. The keys:

* ``parameters:<node name>``: the node's parameters, described once in a
  :class:`testbed_common.parameters.Schema` (:data:`SCHEMAS`;
  :meth:`~testbed_common.parameters.Schema.markdown_table`);
* ``topics:<group>``: the topics of one group of :data:`testbed_common.contract.GROUPS`
  (type, QoS, publishers, subscribers, content), from :data:`testbed_common.contract.TOPICS`;
* ``services``: every service of :data:`testbed_common.contract.SERVICES`.

A table without its markers in the doc, or markers without a table, is an error (exit 2), so a
node that gains a schema, or a contract that gains a topic group, must gain a section in the
doc too. test/test_docs_tables.py checks that the doc equals what this tool writes.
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
SCHEMAS = (('attitude_control.controller_schema', 'SCHEMA'),
           ('attitude_control.estimation.estimator_schema', 'SCHEMA'),
           ('sim_plant.plant_schema', 'SCHEMA'),
           ('testbed_drivers.sabertooth.parameters', 'SCHEMA'),
           ('testbed_drivers.sensor_link.parameters', 'SCHEMA'),
           ('testbed_bringup.nodes.emulated_hardware_node', 'OWN_SCHEMA'))
BEGIN = '<!-- {} begin -->'
END = '<!-- {} end -->'
MARKER = re.compile(r'<!-- ([a-z]+(?::[A-Za-z0-9_]+)?) (begin|end) -->')
#: where a missing table belongs, by the kind of its key
WHERE = {'parameters': 'a subsection for {} under "## Parameters"',
         'topics': 'the table of topic group {} (testbed_common.contract.GROUPS)',
         'services': 'the services table'}


class TableError(ValueError):
    """The doc and the tables do not fit together (markers missing, doubled, unknown)."""


def schemas():
    """The node schemas of :data:`SCHEMAS`."""
    return [getattr(importlib.import_module(m), a) for m, a in SCHEMAS]


def table(schema):
    """The doc table of ``schema`` (:meth:`~testbed_common.parameters.Schema.markdown_table`)."""
    return schema.markdown_table()


def cell(text):
    """``text`` made safe for a table cell (a '|' would end it)."""
    return str(text).replace('|', r'\|')


def _names(items):
    return ', '.join(items) or '-'


def qos_text(topic):
    """The QoS cell of ``topic``: the profile its publishers offer, the ones its subscribers
    read it with where they differ, and the lockstep profile where lockstep runs use it.
    """
    from testbed_common.contract import PROFILES

    def named(name):
        return f'{name.replace("_", " ")} ({PROFILES[name].describe()})'
    text = named(topic.qos)
    if topic.read_with() != (topic.qos,):
        text = f'written {text}; read with {" and ".join(named(n) for n in topic.read_with())}'
    if topic.lockstep:
        text += f'; lockstep runs: {PROFILES["lockstep"].describe()}'
    return text


def topic_table(group):
    """The doc table of the contract's topics of ``group``."""
    from testbed_common import contract
    rows = ['| topic | type | QoS | published by | subscribed by | content |',
            '|---|---|---|---|---|---|']
    for t in contract.TOPICS.values():
        if t.group == group:
            rows.append(f'| `{t.name}` | {t.type} | {cell(qos_text(t))} | '
                        f'{cell(_names(t.publishers))} | {cell(_names(t.subscribers))} | '
                        f'{cell(t.content)} |')
    return '\n'.join(rows)


def service_table():
    """The doc table of the contract's services."""
    from testbed_common import contract
    rows = ['| service | type | served by | effect |', '|---|---|---|---|']
    for s in contract.SERVICES.values():
        rows.append(f'| `{s.name}` | {s.type} | {cell(_names(s.servers))} | {cell(s.effect)} |')
    return '\n'.join(rows)


def all_tables():
    """marker key -> generated table, every table of the doc."""
    from testbed_common import contract
    out = {f'parameters:{s.node}': table(s) for s in schemas()}
    out.update({f'topics:{g}': topic_table(g) for g in contract.GROUPS})
    out['services'] = service_table()
    return out


def render(doc, tables):
    """``doc`` with the block between each key's markers replaced by ``tables[key]``;
    TableError if a key's markers are missing, doubled or out of order, or the doc has
    markers of a key that has no table.
    """
    unknown = sorted({key for key, _kind in MARKER.findall(doc)} - set(tables))
    if unknown:
        raise TableError(f'docs/interfaces.md: {unknown[0]}: markers with no table '
                         f'(known: {", ".join(tables)})')
    for key, text in tables.items():
        begin, end = BEGIN.format(key), END.format(key)
        if doc.count(begin) != 1 or doc.count(end) != 1:
            kind, _, name = key.partition(':')
            raise TableError(f'docs/interfaces.md: needs exactly one "{begin}" and one "{end}" '
                             f'line (found {doc.count(begin)} and {doc.count(end)}): add '
                             f'{WHERE[kind].format(name)}')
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
    return doc, render(doc, all_tables())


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
        print('docs/interfaces.md: tables up to date')
        return 0
    if args.check:
        sys.stdout.writelines(difflib.unified_diff(
            old.splitlines(True), new.splitlines(True), 'docs/interfaces.md (as it is)',
            'docs/interfaces.md (generated)'))
        print('docs/interfaces.md: tables are stale: run '
              '.venv/bin/python tools/interface_tables.py', file=sys.stderr)
        return 1
    with open(DOC, 'w', encoding='utf-8') as f:
        f.write(new)
    print('docs/interfaces.md: tables rewritten')
    return 0


if __name__ == '__main__':
    sys.exit(main())
