"""config/fusion.yaml documents every engine parameter and stays in step with the code."""

import pathlib

import yaml

from gnss_ins_fusion.core.config import PARAMS, defaults, engine_config, yaml_document
from gnss_ins_fusion.ros.fusion_node import NODE_PARAMS

YAML = pathlib.Path(__file__).resolve().parent.parent / 'config' / 'fusion.yaml'


def test_yaml_file_is_the_generated_document():
    assert YAML.read_text() == yaml_document(extra=NODE_PARAMS), (
        'config/fusion.yaml is stale: python -m gnss_ins_fusion.core.config > config/fusion.yaml')


def _flatten(d, prefix=''):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flatten(v, f'{prefix}{k}.')
        else:
            yield f'{prefix}{k}', v


def test_every_parameter_is_documented_with_its_default():
    text = YAML.read_text()
    values = dict(_flatten(yaml.safe_load(text)['/**']['ros__parameters']))
    for p in PARAMS:
        leaf = p.name.rsplit('.', 1)[1]
        assert f'{leaf}:' in text and p.description in text, p.name
        if p.default is not None:
            assert values[p.name] == p.default, p.name
    # and the file loads back into a valid configuration
    for name, (default, _, text) in NODE_PARAMS.items():
        assert text in YAML.read_text() and name in values, name
    engine_config({k: v for k, v in values.items() if k not in NODE_PARAMS})
    assert set(values) <= set(defaults()) | set(NODE_PARAMS)


def test_stack_file_is_the_generated_document_and_complete():
    from gnss_ins_fusion.ros import fusion_node, integrity_node
    from gnss_ins_fusion.core.config import stack_document
    path = YAML.parent / 'stack.yaml'
    assert path.read_text() == stack_document(), (
        'config/stack.yaml is stale: python -m gnss_ins_fusion.core.config stack > '
        'config/stack.yaml')
    doc = yaml.safe_load(path.read_text())
    shared = dict(_flatten(doc['/**']['ros__parameters']))
    fusion = dict(_flatten(doc['fusion_node']['ros__parameters']))
    monitor = dict(_flatten(doc['integrity_monitor']['ros__parameters']))
    # each engine parameter once; what the monitor reads is in the shared section
    assert set(shared) | set(fusion) >= {p.name for p in PARAMS if p.default is not None}
    assert not set(shared) & set(fusion)
    assert all(k.startswith(integrity_node.SHARED_PREFIXES) or
               k in integrity_node.SHARED_NODE_PARAMS for k in shared)
    assert set(monitor) | set(integrity_node.SHARED_NODE_PARAMS) == set(
        integrity_node.NODE_PARAMS)
    assert set(fusion_node.NODE_PARAMS) <= set(fusion) | set(shared)
