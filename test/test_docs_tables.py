"""docs/interfaces.md's generated tables (tools/interface_tables.py): the parameter tables are
the schemas', the topic and service tables the topic contract's (testbed_common.contract).

A schema or contract change (a new parameter or topic, another default, bound, QoS or
description) without rerunning the tool fails here with the diff; every parameter of every
node schema appears in the doc, in its node's block, with its rule in words, default and
run-time flag; every topic and service of the contract has its row, and every topic or service
name the prose quotes is one of the contract.
"""
import importlib.util
import pathlib
import re

import pytest

from testbed_common import contract

REPO = pathlib.Path(__file__).resolve().parents[1]
TOOL = REPO / 'tools' / 'interface_tables.py'


def load_tool():
    spec = importlib.util.spec_from_file_location('interface_tables', TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


tool = load_tool()


def block(doc, key):
    """The text between the markers of ``key`` ('parameters:<node>', 'topics:<group>',
    'services').
    """
    begin, end = tool.BEGIN.format(key), tool.END.format(key)
    assert doc.count(begin) == 1 and doc.count(end) == 1, f'markers of {key}'
    return doc[doc.index(begin) + len(begin):doc.index(end)]


def table_rows(text):
    """First cell -> the cells of each table row of ``text`` whose first cell is code."""
    out = {}
    for line in text.splitlines():
        if line.startswith('| `'):
            cells = [c.strip() for c in re.split(r'(?<!\\)\|', line)[1:-1]]
            out[cells[0]] = cells
    return out


def test_doc_tables_equal_the_generated_ones():
    old, new = tool.generated()
    if old != new:
        import difflib
        diff = ''.join(difflib.unified_diff(old.splitlines(True), new.splitlines(True),
                                            'docs/interfaces.md', 'generated'))
        pytest.fail('docs/interfaces.md tables differ from the schemas and the contract: run '
                    f'.venv/bin/python tools/interface_tables.py\n{diff}')


def test_every_schema_parameter_is_in_its_nodes_table_with_its_rule():
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    schemas = tool.schemas()
    assert {s.node for s in schemas} >= {'attitude_controller', 'sim_plant',
                                         'sabertooth_driver', 'sensor_link_driver'}
    for schema in schemas:
        text = block(doc, f'parameters:{schema.node}')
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
    tables = tool.all_tables()
    for key, where in (('parameters:sim_plant', '## Parameters'),
                       ('topics:sensors', 'topic group sensors'),
                       ('services', 'services table')):
        without = doc.replace(tool.BEGIN.format(key), '')
        with pytest.raises(tool.TableError, match=where):
            tool.render(without, tables)
    for key in ('parameters:no_such_node', 'topics:no_such_group'):
        extra = doc + f'\n<!-- {key} begin -->\n<!-- {key} end -->\n'
        with pytest.raises(tool.TableError, match=key):
            tool.render(extra, tables)
    begin, end = tool.BEGIN.format('services'), tool.END.format('services')
    i, j = doc.index(begin), doc.index(end)
    swapped = doc[:i] + end + doc[i + len(begin):j] + begin + doc[j + len(end):]
    with pytest.raises(tool.TableError, match='comes before'):
        tool.render(swapped, tables)


def cell(text):
    """A table cell as the doc must hold it: every '|' escaped (written here, not taken from
    the code under test).
    """
    return str(text).replace('|', '\\|')


def test_table_cells_escape_pipes():
    assert cell('| |q| - 1 |') == r'\| \|q\| - 1 \|'
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    for schema in tool.schemas():
        for line in block(doc, f'parameters:{schema.node}').splitlines():
            if line.startswith('| `'):
                cells = line.replace(r'\|', '').split('|')
                assert len(cells) == 9, line        # 7 columns between 8 bars


def test_each_table_sits_in_its_section():
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    sections = {'services': 'Services'}
    sections.update({f'topics:{g}': title for g, title in contract.GROUPS.items()})
    sections.update({f'parameters:{s.node}': 'Parameters' for s in tool.schemas()})
    for key, title in sections.items():
        at = doc.index(tool.BEGIN.format(key))
        heading = [h for h in re.findall(r'^## (.+)$', doc[:at], re.M)][-1]
        assert heading.startswith(title), (key, heading)


def test_source_paths_named_by_the_doc_exist():
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    paths = set(re.findall(r'`([\w/.-]+\.(?:py|yaml|xml|md))`', doc))
    assert 'tools/interface_tables.py' in paths
    for p in paths:
        where = [REPO / p, REPO / 'src' / p.split('/')[0] / p]
        assert any(w.exists() for w in where), p


#: rclpy policy -> the words the doc uses (written here, not taken from the tool)
WORDS = {'BEST_EFFORT': 'best effort', 'RELIABLE': 'reliable', 'VOLATILE': 'volatile',
         'TRANSIENT_LOCAL': 'transient local'}
#: contract profile -> the rclpy profile the nodes use
RCLPY = {'sensor': 'SENSOR_QOS', 'command': 'COMMAND_QOS', 'estop_latched': 'ESTOP_QOS',
         'estop_volatile': 'ESTOP_VOLATILE_QOS', 'telemetry': 'TELEMETRY_QOS',
         'lockstep': 'LOCKSTEP_QOS'}


def qos_words(profile_name):
    """The doc's words for the rclpy profile of ``profile_name``."""
    from rclpy.qos import HistoryPolicy
    from testbed_common.nodes import topics
    p = getattr(topics, RCLPY[profile_name])
    history = ('keep all' if p.history == HistoryPolicy.KEEP_ALL else f'keep last {p.depth}')
    return f'{WORDS[p.reliability.name]}, {WORDS[p.durability.name]}, {history}'


def test_every_topic_has_its_row_in_its_groups_table():
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    for group in contract.GROUPS:
        found = table_rows(block(doc, f'topics:{group}'))
        mine = {f'`{t.name}`': t for t in contract.TOPICS.values() if t.group == group}
        assert set(found) == set(mine), group
        for key, t in mine.items():
            name, msgtype, qos, pubs, subs, content = found[key]
            assert msgtype == t.type
            assert qos.startswith(f'{"written " if t.read_qos else ""}'
                                  f'{t.qos.replace("_", " ")} ({qos_words(t.qos)})'), t.name
            for read in t.read_qos:
                assert f'{read.replace("_", " ")} ({qos_words(read)})' in qos, t.name
            assert ('lockstep runs: reliable, volatile, keep all' in qos) == t.lockstep, t.name
            assert pubs == cell(', '.join(t.publishers)), t.name
            assert subs == cell(', '.join(t.subscribers) or '-'), t.name
            assert content == cell(t.content), t.name


def test_every_service_has_its_row():
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    found = table_rows(block(doc, 'services'))
    assert set(found) == {f'`{name}`' for name in contract.SERVICES}
    for name, s in contract.SERVICES.items():
        _, srvtype, servers, effect = found[f'`{name}`']
        assert (srvtype, servers, effect) == (s.type, cell(', '.join(s.servers)),
                                              cell(s.effect)), name


def prose(doc):
    """``doc`` without its generated blocks."""
    return re.sub(r'<!-- (\S+) begin -->.*?<!-- \1 end -->', '', doc, flags=re.S)


#: a topic or service name in backticks: lower-case segments with at least one slash
QUOTED_NAME = re.compile(r'`((?:~|/)?[a-z][a-z0-9_]*(?:/[a-z][a-z0-9_]*)+'
                         r'|(?:~/|/)[a-z][a-z0-9_]*)`')


def unknown_names(text):
    """The names quoted in ``text`` that are no topic or service of the contract, as written
    or resolved (under a namespace, or a private service under one of its servers).
    """
    known = []
    for name in contract.TOPICS:
        known.append(re.escape(name) if name.startswith('/') else
                     r'(?:/[a-z0-9_]+)*/' + re.escape(name) + '|' + re.escape(name))
    for name, s in contract.SERVICES.items():
        if name.startswith('~/'):
            servers = '|'.join(map(re.escape, s.servers))
            known.append(re.escape(name) + r'|(?:/[a-z0-9_]+)*/(?:' + servers + ')/'
                         + re.escape(name[2:]))
        else:
            known.append(r'(?:/[a-z0-9_]+)*/' + re.escape(name) + '|' + re.escape(name))
    pattern = re.compile('|'.join(f'(?:{k})' for k in known))
    return sorted({n for n in QUOTED_NAME.findall(text) if not pattern.fullmatch(n)})


def test_every_name_the_prose_quotes_is_in_the_contract():
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    quoted = QUOTED_NAME.findall(prose(doc))
    assert {'wheels/voltage_cmd', '/clock', '~/reset_estop'} <= set(quoted)   # the check sees
    assert unknown_names(prose(doc)) == []


def test_the_name_check_reports_what_the_contract_lacks():
    text = ('`imu/temperature`, `/tb2/imu/data`, `/tb2/sim_plant/reset_estop`, '
            '`/tb2/estimator/reset_estop`, `/clock`, `/tb2/clock`, `config/`, `a/b.py`, '
            '`controller/arm`, `/lab/tb2/controller/arm`')
    assert unknown_names(text) == ['/tb2/clock', '/tb2/estimator/reset_estop',
                                   'imu/temperature']


def test_contract_covers_the_documented_topics():
    # the bag tools record the contract's topics with the contract's types and offered QoS
    from testbed_bringup.bags import contract as bags
    from testbed_common.nodes import topics
    assert bags.WHEEL_NAMES == topics.WHEEL_NAMES == ('wheel_x', 'wheel_y', 'wheel_z')
    assert list(bags.TOPICS) == list(contract.TOPICS)
    for name, (msgtype, offered) in bags.TOPICS.items():
        t = contract.TOPICS[name]
        assert (msgtype, offered) == (t.type, contract.PROFILES[t.qos]), name
    doc = pathlib.Path(tool.DOC).read_text(encoding='utf-8')
    for name in contract.TOPICS:
        assert f'`{name}`' in doc, name
    assert '## Parameters' in doc
