"""
The integrity monitor's two ways of passing on an excluded signal (``output.excluded_action``).

`IntegrityMonitorNode._publish_obs` and ``_publish_fix`` on a stand-in node (no DDS): 'remove'
drops the excluded satellites' rows (a table with none left is not sent) and an excluded
fix; 'flag' keeps every row with ``FLAG_EXCLUDED`` set on the excluded ones and passes the
fix on as STATUS_NO_FIX.  Over DDS, test_integrity_node runs the stack with each action
once (flagged satellites read by the filter, a removed fix jump).
"""

import collections
import types

from gnss_ins_fusion.core.gnss import obs_table
from gnss_ins_fusion.msgs import obs_cloud
from gnss_ins_fusion.ros.integrity_node import IntegrityMonitorNode
import pytest
from sensor_msgs.msg import NavSatFix, PointCloud2


class _Node:
    """What the two methods use of the node: the action, the counts, the publishers."""

    def __init__(self, flag):
        self.flag = flag
        self.published = collections.Counter()
        self.sent = []
        self.pub_obs = self.pub_fix = types.SimpleNamespace(publish=self.sent.append)


def _table(svids=(3, 7, 12)):
    table = obs_table.empty(len(svids))
    table['constellation'] = ord('G')
    table['svid'] = svids
    table['gps_week'] = 2150
    table['gps_tow'] = 100.0
    table['pseudorange'] = 2.2e7
    table['integrity_flags'] = 0
    return table


@pytest.mark.parametrize('flag', [False, True])
def test_excluded_satellites_removed_or_flagged(flag):
    node, table = _Node(flag), _table()
    msg = PointCloud2()
    obs_cloud.obs_table_to_pointcloud2(msg, table, 1000.0)
    res = types.SimpleNamespace(excluded=['G07'], screened=object())
    IntegrityMonitorNode._publish_obs(node, res, msg, table)
    out, _ = obs_cloud.obs_table_from_pointcloud2(node.sent[-1])
    if flag:
        assert obs_table.sat_ids(out) == ['G03', 'G07', 'G12']
        assert list(out['integrity_flags'] & obs_table.FLAG_EXCLUDED) == [0, 1, 0]
    else:
        assert obs_table.sat_ids(out) == ['G03', 'G12']
        assert not (out['integrity_flags'] & obs_table.FLAG_EXCLUDED).any()
    # nothing excluded: the message itself, unchanged
    nothing = types.SimpleNamespace(excluded=[], screened=object())
    IntegrityMonitorNode._publish_obs(node, nothing, msg, table)
    assert node.sent[-1] is msg and node.published['observations'] == 2
    # the epoch failed and could not be repaired: every satellite excluded
    failed = types.SimpleNamespace(excluded=[], screened=None)
    IntegrityMonitorNode._publish_obs(node, failed, msg, table)
    if flag:
        out, _ = obs_cloud.obs_table_from_pointcloud2(node.sent[-1])
        assert list(out['integrity_flags'] & obs_table.FLAG_EXCLUDED) == [1, 1, 1]
    else:
        assert len(node.sent) == 2 and node.published['observations'] == 2   # not sent


@pytest.mark.parametrize('flag', [False, True])
def test_an_excluded_fix_removed_or_passed_as_no_fix(flag):
    node = _Node(flag)
    ok, bad = NavSatFix(), NavSatFix()
    ok.status.status = bad.status.status = 0               # STATUS_FIX
    IntegrityMonitorNode._publish_fix(node, types.SimpleNamespace(screened=object()), ok)
    IntegrityMonitorNode._publish_fix(node, types.SimpleNamespace(screened=None), bad)
    if flag:
        assert node.sent == [ok, bad] and bad.status.status == -1 and ok.status.status == 0
    else:
        assert node.sent == [ok] and node.published['fix'] == 1
