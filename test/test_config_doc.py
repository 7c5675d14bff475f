"""config/fusion.yaml and config/stack.yaml: generated from the registry, complete, in step."""

import pathlib

from gnss_ins_fusion.apps.config_doc import fusion_document, stack_document
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.param_spec import FUSION_NODE, MONITOR_NODE
from gnss_ins_fusion.core.params import PARAMS, program_params, validate
from gnss_ins_fusion.msgs.param_file import read_param_file
import yaml

CONFIG = pathlib.Path(__file__).resolve().parent.parent / 'config'


def _flatten(d, prefix=''):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flatten(v, f'{prefix}{k}.')
        else:
            yield f'{prefix}{k}', v


def test_yaml_file_is_the_generated_document():
    assert (CONFIG / 'fusion.yaml').read_text() == fusion_document(), (
        'config/fusion.yaml is stale: python -m gnss_ins_fusion.apps.config_doc > '
        'config/fusion.yaml')


def test_every_parameter_is_documented_with_its_default():
    text = (CONFIG / 'fusion.yaml').read_text()
    values = dict(_flatten(yaml.safe_load(text)['/**']['ros__parameters']))
    for p in PARAMS:
        leaf = p.name.rsplit('.', 1)[1]
        assert f'{leaf}:' in text and p.description in text, p.name
        if p.default is not None:
            assert values[p.name] == p.default, p.name
        else:
            assert p.name not in values, p.name        # unset: shown commented out
    # exactly the registry's keys, and the file loads back into a valid configuration
    assert set(values) == {p.name for p in PARAMS if p.default is not None}
    merged, unknown = validate(values)
    assert unknown == []
    engine_config(merged)


def test_stack_file_is_the_generated_document_and_complete():
    path = CONFIG / 'stack.yaml'
    assert path.read_text() == stack_document(), (
        'config/stack.yaml is stale: python -m gnss_ins_fusion.apps.config_doc stack > '
        'config/stack.yaml')
    doc = yaml.safe_load(path.read_text())
    shared = set(dict(_flatten(doc['/**']['ros__parameters'])))
    fusion = set(dict(_flatten(doc['fusion_node']['ros__parameters'])))
    monitor = set(dict(_flatten(doc['integrity_monitor']['ros__parameters'])))
    assert not shared & fusion and not shared & monitor and not fusion & monitor
    # each node reads from the file exactly its own keys (those with a default)
    for program, own in ((FUSION_NODE, fusion), (MONITOR_NODE, monitor)):
        keys = {p.name for p in program_params(program) if p.default is not None}
        assert keys == shared | own, program
        got = read_param_file(path, (program,), strict=True)
        assert set(got) == keys, program
