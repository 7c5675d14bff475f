"""
Every parameter of every program, declared once: engine, fusion node, monitor, replay.

Keys are dotted (``imu.grade``); each `ParamSpec` gives its default, unit, range or choices,
description and the programs that read it (``uses``).  The nodes declare exactly their
keys, replay and the offline monitor read theirs from the same YAML file, and
``config/fusion.yaml`` is generated from this list (`gnss_ins_fusion.apps.config_doc`).
A default of None means unset: an IMU noise key then comes from the grade preset.

The declarations live by domain in `params_sensors` (IMU, states, GNSS models, integrity),
`params_filter` (filter, start-up, vehicle constraints, adaptation, gates) and `params_io`
(inputs, topics, outputs); this module is the one registry every program reads.
"""

from gnss_ins_fusion.core.param_spec import (FUSION_NODE, MONITOR, MONITOR_NODE, ParamSpec,
                                             PROGRAMS, REPLAY, validate as _validate)
from gnss_ins_fusion.core.params_filter import FILTER_SPECS, KINDS, VEHICLE_SWITCHES
from gnss_ins_fusion.core.params_io import IO_SPECS
from gnss_ins_fusion.core.params_sensors import SENSOR_SPECS

# the engine keys the integrity monitor node reads too (the GNSS models and the tests)
MONITOR_PREFIXES = ('gnss.', 'tight.', 'integrity.')
_ENGINE_USERS = (FUSION_NODE, REPLAY, MONITOR)
_ENGINE = SENSOR_SPECS + FILTER_SPECS


def _engine_uses(spec):
    uses = _ENGINE_USERS + ((MONITOR_NODE,) if spec.name.startswith(MONITOR_PREFIXES) else ())
    return ParamSpec(**{**spec.__dict__, 'uses': uses})


PARAMS = [_engine_uses(p) for p in _ENGINE] + IO_SPECS
PARAM_BY_NAME = {p.name: p for p in PARAMS}
ENGINE_KEYS = frozenset(p.name for p in _ENGINE)


def program_params(program):
    """Return the declarations a program reads, in registry order."""
    return [p for p in PARAMS if program in p.uses]


def defaults():
    """Return every parameter's default, {dotted key: default}."""
    return {p.name: p.default for p in PARAMS}


def vehicle_switch(params, key):
    """
    Return a switch of `VEHICLE_SWITCHES` (``nhc.enable``, ``zupt.enable``) as used.

    ``params`` a merged dictionary (`validate`): the key's own true or false where given,
    else the value ``vehicle.kind`` implies.
    """
    value = params[key]
    return bool(VEHICLE_SWITCHES[params['vehicle.kind']][key] if value is None else value)


def validate(params, program=None):
    """
    Check and convert values against the registry: (every key with its value, unknown keys).

    ``program`` (one of `PROGRAMS`): only its keys; raises ValueError, one line naming each
    bad key with its value, expected type, range and unit.
    """
    return _validate(PARAMS, params, program)


__all__ = ['ENGINE_KEYS', 'KINDS', 'PARAMS', 'PARAM_BY_NAME', 'PROGRAMS', 'ParamSpec',
           'VEHICLE_SWITCHES', 'defaults', 'program_params', 'validate', 'vehicle_switch']
