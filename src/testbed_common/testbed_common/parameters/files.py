"""Parameter files and ``--ros-args`` checked against a node's :class:`~.schema.Schema` before
the node runs (pure, no rclpy).

rcl applies a parameter file silently: a section whose node name matches no node (a typo, a
namespace the file did not foresee) is skipped, an unknown key is kept as an undeclared
override, a missing key leaves the built-in default. Here each of those refuses the start, with
the file, the section or key, and the rule:

* a file given to a node must have a section that matches that node's fully qualified name
  (rcl's rules: ``/ns/node``, a bare ``node`` is ``/node``, ``*`` one name token, ``**`` any
  number of tokens, so ``/**/attitude_controller`` matches the node in any namespace), and a
  section that names the node (or nearly: a typo) must match it; sections of other nodes are
  skipped, as rcl does (one file for several nodes: :func:`file_sections`);
* every key of a matching section (nested mappings flatten to dotted names) and of a
  ``-p name:=value`` override must be a parameter of the schema;
* every required parameter must be given, and every value must pass its rule.

Sources override in rcl's order: files in command-line order, then ``-p`` overrides.
"""
from dataclasses import dataclass, field
import difflib
import re

import yaml

from .schema import ParamError

COMMAND_LINE = 'command line'


@dataclass
class RosArgs:
    """What ``--ros-args`` says about parameters and names."""

    params_files: list = field(default_factory=list)
    overrides: list = field(default_factory=list)      # (node or '', name, value)
    node_name: str = None                              # -r __node:=...
    namespace: str = None                              # -r __ns:=...


_NO_VALUE = {'--enable-rosout-logs', '--disable-rosout-logs', '--enable-stdout-logs',
             '--disable-stdout-logs', '--enable-external-lib-logs',
             '--disable-external-lib-logs'}


def parse_ros_args(argv):
    """The parameter-related content of a process's arguments (``sys.argv``)."""
    out = RosArgs()
    inside = False
    it = iter(argv or [])
    for arg in it:
        if arg == '--ros-args':
            inside = True
            continue
        if not inside:
            continue
        if arg == '--':
            inside = False
            continue
        if arg in _NO_VALUE:
            continue
        if arg in ('-p', '--param', '--params-file', '-r', '--remap', '-e', '--enclave',
                   '--log-level', '--log-config-file'):
            value = next(it, None)
            if value is None:
                raise ParamError(f'{COMMAND_LINE}: {arg} needs a value')
            if arg == '--params-file':
                out.params_files.append(value)
            elif arg in ('-p', '--param'):
                out.overrides.append(_override(value))
            elif arg in ('-r', '--remap'):
                target, _, to = value.partition(':=')
                node, _, name = target.rpartition(':')
                if name == '__node':
                    out.node_name = to
                elif name == '__ns':
                    out.namespace = to
    return out


def _override(text):
    if ':=' not in text:
        raise ParamError(f'{COMMAND_LINE}: -p {text}: expected name:=value')
    target, _, value = text.partition(':=')
    node, _, name = target.rpartition(':')
    try:
        parsed = yaml.safe_load(value) if value != '' else ''
    except yaml.YAMLError as exc:
        raise ParamError(f'{COMMAND_LINE}: -p {text}: value is not YAML ({exc})') from None
    return node, name, parsed


def _pattern_regex(pattern):
    """rcl's node-name wildcards as a regular expression over a fully qualified name."""
    if not pattern.startswith('/'):
        pattern = '/' + pattern
    parts = []
    for token in pattern.strip('/').split('/'):
        if token == '**':
            parts.append('(?:/[^/]+)*')
        elif token == '*':
            parts.append('/[^/]+')
        else:
            parts.append('/' + re.escape(token).replace(r'\*', '[^/]*'))
    return re.compile(''.join(parts) + '$')


def matches(pattern, fqn):
    """True if a parameter-file node key (``pattern``) applies to the node named ``fqn``."""
    return bool(_pattern_regex(pattern).match(fqn)) or (
        pattern.strip('/') == '**' and fqn.startswith('/'))


def flatten(mapping, prefix=''):
    """Nested mappings -> ``{dotted.name: value}``."""
    out = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def sections(path):
    """``[(node key, {flat name: value})]`` of a parameter file; ParamError naming the file on
    anything rcl would not read as a parameter file.
    """
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise ParamError(f'{path}: cannot read the parameter file ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise ParamError(f'{path}: not valid YAML ({exc})') from None
    if not isinstance(data, dict) or not data:
        raise ParamError(f'{path}: a parameter file is a mapping of node names to '
                         f'ros__parameters; got {type(data).__name__}')
    out = []

    def walk(node, keys):
        for key, value in node.items():
            if key == 'ros__parameters':
                if not isinstance(value, dict):
                    raise ParamError(f'{path}: {"/".join(keys)}: ros__parameters must be a '
                                     f'mapping')
                out.append(('/'.join(keys), flatten(value)))
            elif isinstance(value, dict):
                walk(value, keys + [str(key)])
            else:
                raise ParamError(f'{path}: {"/".join(keys + [str(key)])}: expected a node '
                                 f'name holding ros__parameters, got a value')
    walk(data, [])
    return out


def gather(schema, fqn, ros_args, extra=None):
    """The values a node named ``fqn`` is given, checked against ``schema``.

    Args:
        schema: the node's :class:`~.schema.Schema`.
        fqn: its fully qualified name (``/ns/name``).
        ros_args: :class:`RosArgs` of the process.
        extra: ``{name: value}`` given in code (e.g. a node's parameter_overrides), applied
            last, source 'parameter overrides'.

    Returns:
        ``(given, origin)``: ``{name: value}`` and ``{name: source}`` (file path or
        'command line'); raises ParamError naming the file and the section or key.
    """
    given, origin = {}, {}
    node_name = fqn.rsplit('/', 1)[-1]
    for path in ros_args.params_files:
        for key, values in file_sections(path, fqn):
            for name, value in values.items():
                if not schema.known(name):
                    raise ParamError(f'{path}: {key}: {name}: unknown parameter of '
                                     f'{schema.node}{_near(name, schema)}')
                given[name], origin[name] = value, path
    for node, name, value in ros_args.overrides:
        if node and node not in (node_name, fqn, fqn.lstrip('/')):
            continue            # -p other_node:name:=value is for another node
        if not schema.known(name):
            raise ParamError(f'{COMMAND_LINE}: -p {name}: unknown parameter of '
                             f'{schema.node}{_near(name, schema)}')
        given[name], origin[name] = value, COMMAND_LINE
    for name, value in (extra or {}).items():
        if not schema.known(name):
            raise ParamError(f'parameter overrides: {name}: unknown parameter of '
                             f'{schema.node}{_near(name, schema)}')
        given[name], origin[name] = value, 'parameter overrides'
    return given, origin


def _aimed_at(key, node_name):
    """True if section ``key`` names ``node_name`` (or nearly: a typo), whatever namespace."""
    last = key.rstrip('/').rsplit('/', 1)[-1]
    if '*' in last:
        return False
    return last == node_name or difflib.SequenceMatcher(None, last, node_name).ratio() >= 0.8


def file_sections(path, fqn):
    """The sections of parameter file ``path`` that apply to the node named ``fqn``.

    A file may hold sections for several nodes (rcl skips the others, and so does this); but a
    section that names this node, or nearly (a typo), and does not match ``fqn`` (another
    namespace), and a file with no section for this node at all, are mistakes rcl would pass
    over in silence: ParamError naming the file and the section.
    """
    node_name = fqn.rsplit('/', 1)[-1]
    found = sections(path)
    for key, _values in found:
        if not matches(key, fqn) and _aimed_at(key, node_name):
            raise ParamError(
                f'{path}: section {key!r} matches no node: this process runs '
                f'{fqn} (write /**/{node_name} to match it in any namespace)')
    mine = [(key, values) for key, values in found if matches(key, fqn)]
    if not mine:
        raise ParamError(
            f'{path}: no section matches {fqn} (sections '
            f'{", ".join(repr(k) for k, _v in found)}): section matches no node; write '
            f'/**/{node_name} to match it in any namespace')
    return mine


def node_values(paths, fqn):
    """``{flat name: value}`` that parameter files ``paths`` give the node named ``fqn``
    (later files and later sections win, as with ``--params-file``); no schema check. For
    tools that read a node's files (launchers, bridges): they match sections as rcl does
    (``/**/name``, namespaces), which a plain ``doc['name']`` lookup does not.
    """
    out = {}
    for path in paths:
        for key, values in sections(path):
            if matches(key, fqn):
                out.update(values)
    return out


def _near(name, schema):
    """' (did you mean X?)' for a near miss."""
    close = difflib.get_close_matches(name, list(schema.params), n=1, cutoff=0.75)
    return f' (did you mean {close[0]}?)' if close else ''
