"""
A parameter's declaration and the one check of a value against it.

`ParamSpec` says what a key is (default, unit, range or choices, length for vectors, the
programs that read it); `check_value` converts a value read from a YAML file, a ROS
parameter or a command line to the declared type, or says in one line why it cannot;
`validate` does it for a whole dictionary.  The declarations themselves are in
`gnss_ins_fusion.core.params`.
"""

import dataclasses
import math
import re

# the programs that read parameters (a `ParamSpec.uses` names some of them)
FUSION_NODE = 'fusion_node'
MONITOR_NODE = 'integrity_monitor'
REPLAY = 'replay'
MONITOR = 'monitor'             # the offline `gnss-ins-fusion monitor`
PROGRAMS = (FUSION_NODE, MONITOR_NODE, REPLAY, MONITOR)


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: name, default, unit, description, range or choices, vector length, uses.

    ``default`` None means unset (from the IMU grade preset, from ``vehicle.kind``, or
    unknown); ``lo``/``hi`` bound a number or every element of a vector of ``length``
    numbers (tuples: one bound per element, e.g. latitude, longitude, height); ``uses``: the
    programs of `PROGRAMS` that read it; ``value_type`` 'bool' makes an unset-default key a
    switch (true, false or unset).
    """

    name: str
    default: object
    unit: str
    description: str
    lo: float = None
    hi: float = None
    choices: tuple = None
    length: int = None
    uses: tuple = PROGRAMS
    value_type: str = None

    @property
    def kind(self):
        """Return one of 'bool', 'choice', 'str', 'int', 'vector', 'float'."""
        if self.value_type is not None:
            return self.value_type
        if self.choices is not None:
            return 'choice'
        if self.length is not None:
            return 'vector'
        for kind, typ in (('bool', bool), ('str', str), ('int', int)):
            if isinstance(self.default, typ):
                return kind
        return 'float'

    def expected(self):
        """Say what a value must be, with the unit and the range."""
        if isinstance(self.lo, tuple):
            rng = ' in ' + ', '.join(f'[{_num(a)}, {_num(b)}]' for a, b in zip(self.lo, self.hi))
        else:
            rng = f' in [{_num(self.lo)}, {_num(self.hi)}]' if self.lo is not None else ''
        kind = self.kind
        if kind == 'choice':
            what = f'one of {list(self.choices)}'
        elif kind == 'vector':
            what = f'a list of {self.length} finite numbers{rng}'
        else:
            what = {'bool': 'true or false', 'str': 'a string', 'int': f'a whole number{rng}',
                    'float': f'a number{rng}'}[kind]
        return f'{what} (unit: {self.unit})'


# a ROS 2 topic name (design article "Topic and Service name mapping"): tokens of letters,
# digits and underscores, not starting with a digit, separated by single slashes; an optional
# leading slash or private-namespace tilde
_TOPIC_NAME = re.compile(r'^(~/?|/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$')
TOPIC_KEYS = 'topics.'          # keys under this section are topic names


def _num(x):
    return f'{x:g}'


def _number(value):
    """``value`` as a float (YAML 1.1 reads 1e-5 as a string), or None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def _in_range(spec, x, k=None):
    lo, hi = spec.lo, spec.hi
    if isinstance(lo, tuple):
        lo, hi = lo[k], hi[k]
    return not math.isnan(x) and (lo is None or lo <= x <= hi)


def check_value(spec, value):
    """
    Convert ``value`` to the type ``spec`` declares: (value, None) or (None, error line).

    None, and NaN (or a vector of NaN), mean unset for a key whose default is unset; for any
    other key None (a YAML ``~`` or an empty value) is an error like any bad value.
    """
    if spec.default is None and (value is None or _all_nan(value)):
        return None, None
    kind = spec.kind
    ok = None
    if kind == 'bool':
        ok = value if isinstance(value, bool) else None
    elif kind == 'choice':
        ok = value if isinstance(value, str) and value in spec.choices else None
    elif kind == 'str':
        ok = value if isinstance(value, str) else None
        # '' is 'none' for the topics only replay reads (the nodes need a name)
        if (ok is not None and spec.name.startswith(TOPIC_KEYS) and not _TOPIC_NAME.match(ok)
                and not (ok == '' and spec.uses == (REPLAY,))):
            return None, (f'{spec.name}={value!r}: must be a ROS topic name (letters, digits, '
                          f'underscores and single slashes, not starting with a digit)')
    elif kind == 'vector':
        ok = _vector(spec, value)
    else:
        x = _number(value)
        if x is not None and _in_range(spec, x) and (kind == 'float' or x == int(x)):
            ok = float(x) if kind == 'float' else int(x)
    if ok is None:
        return None, f'{spec.name}={value!r}: must be {spec.expected()}'
    return ok, None


def _all_nan(value):
    if isinstance(value, float):
        return math.isnan(value)
    if isinstance(value, (list, tuple)) and value:
        return all(isinstance(v, float) and math.isnan(v) for v in value)
    return False


def _vector(spec, value):
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        return None
    if len(value) != spec.length:
        return None
    out = [_number(v) if not isinstance(v, str) else None for v in value]
    if any(x is None or not math.isfinite(x) or not _in_range(spec, x, k)
           for k, x in enumerate(out)):
        return None
    return out


def validate(specs, params, program=None):
    """
    Check ``params`` against ``specs``: (every key of the program with its value, unknown).

    ``program``: only its keys are returned (the others known to the registry are checked,
    then left out); None: every key.  ``unknown``: the sorted keys no program knows.
    Raises ValueError, one line naming each bad key, its value, the expected type, range
    and unit.
    """
    by_name = {s.name: s for s in specs}
    mine = {s.name for s in specs if program is None or program in s.uses}
    merged = {s.name: list(s.default) if isinstance(s.default, list) else s.default
              for s in specs if s.name in mine}
    unknown = sorted(k for k in params if k not in by_name)
    errors = []
    for key, value in params.items():
        if key not in by_name:
            continue
        # a key of another program is checked too (one file for all), but not returned
        checked, why = check_value(by_name[key], value)
        if why:
            errors.append(why)
        elif key in mine:
            merged[key] = checked
    if errors:
        raise ValueError('invalid parameter ' + '; '.join(errors))
    return merged, unknown
