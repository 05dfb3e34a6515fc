"""docs/interfaces.md's parameter tables are the schemas' (tools/interface_tables.py).

A schema change (a new parameter, another default, bound or description) without rerunning the
tool fails here with the diff; every parameter of every node schema appears in the doc, in its
node's block, with its rule in words, default and run-time flag.
"""
import importlib.util
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
TOOL = REPO / 'tools' / 'interface_tables.py'


def load_tool():
    spec = importlib.util.spec_from_file_location('interface_tables', TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


tool = load_tool()


def block(doc, node):
    """The text between a node's markers."""
    begin, end = tool.BEGIN.format(node), tool.END.format(node)
    assert doc.count(begin) == 1 and doc.count(end) == 1, f'markers of {node}'
    return doc[doc.index(begin) + len(begin):doc.index(end)]


def test_doc_tables_equal_the_generated_ones():
    old, new = tool.generated()
    if old != new:
        import difflib
        diff = ''.join(difflib.unified_diff(old.splitlines(True), new.splitlines(True),
                                            'docs/interfaces.md', 'generated'))
        pytest.fail('docs/interfaces.md parameter tables differ from the schemas: run '
                    f'.venv/bin/python tools/interface_tables.py\n{diff}')


def test_every_schema_parameter_is_in_its_nodes_table_with_its_rule():
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    schemas = tool.schemas()
    assert {s.node for s in schemas} >= {'attitude_controller', 'sim_plant',
                                         'sabertooth_driver', 'sensor_link_driver'}
    for schema in schemas:
        text = block(doc, schema.node)
        rows = {line.split('|')[1].strip(): line for line in text.splitlines()
                if line.startswith('| `')}
        assert set(rows) == {f'`{name}`' for name in schema.params}, schema.node
        for name, p in schema:
            row = rows[f'`{name}`']
            assert f' {cell(p.rule())} |' in row, (schema.node, name, p.rule())
            assert ('**required**' in row) == p.required, (schema.node, name)
            assert row.rstrip().endswith(f'| {"yes" if p.settable else "no"} | '
                                         f'{cell(p.description)} |'), (schema.node, name)


def test_a_stale_table_is_reported_and_rewritten(tmp_path, monkeypatch, capsys):
    _, fresh = tool.generated()
    row = next(line for line in fresh.splitlines() if line.startswith('| `control_rate_hz` |'))
    stale = tmp_path / 'interfaces.md'
    stale.write_text(fresh.replace(row + '\n', '', 1), encoding='utf-8')
    monkeypatch.setattr(tool, 'DOC', str(stale))
    assert tool.main(['--check']) == 1
    out = capsys.readouterr().out
    assert f'+{row}' in out                        # the diff names the missing row
    assert tool.main([]) == 0
    assert stale.read_text(encoding='utf-8') == fresh
    assert tool.main(['--check']) == 0


def test_missing_or_unknown_markers_are_errors():
    doc, _ = tool.generated()
    tables = {s.node: tool.table(s) for s in tool.schemas()}
    without = doc.replace(tool.BEGIN.format('sim_plant'), '')
    with pytest.raises(tool.TableError, match='sim_plant'):
        tool.render(without, tables)
    extra = (doc + '\n<!-- parameters:no_such_node begin -->\n'
             '<!-- parameters:no_such_node end -->\n')
    with pytest.raises(tool.TableError, match='no_such_node'):
        tool.render(extra, tables)


def cell(text):
    """A table cell as the doc must hold it: every '|' escaped (written here, not taken from
    the code under test)."""
    return str(text).replace('|', '\\|')


def test_table_cells_escape_pipes():
    assert cell('| |q| - 1 |') == r'\| \|q\| - 1 \|'
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    for schema in tool.schemas():
        for line in block(doc, schema.node).splitlines():
            if line.startswith('| `'):
                cells = line.replace(r'\|', '').split('|')
                assert len(cells) == 9, line        # 7 columns between 8 bars


def test_doc_keeps_the_topic_contract_reference():
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    assert '`attitude_control/nodes/topics.py`' in doc
    assert '## Parameters' in doc
