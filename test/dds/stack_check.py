"""
Run the stack of `gnss-ins-fusion stack` over DDS, fed by `play`.

Runs inside a private network namespace (see test_integrity_node.py): the stack in one
process (fusion_node reading the monitor's screened tables), from config/stack.yaml, fed by
`play` with a simulated bag of Imu and observation tables that carries a pseudorange step
on one satellite (tight), or of Imu and NavSatFix with a position jump (loose); prints a
JSON summary.

    stack_check.py BAG NAV_FILE STACK_YAML flag|remove tight|loose
"""

import json
import sys

import rclpy
from spin_wait import executor, paced, spin_for, spin_while


def main():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import NavSatFix, PointCloud2

    from gnss_ins_fusion.msgs import obs_cloud, stamps
    from gnss_ins_fusion.core.gnss import obs_table
    from gnss_ins_fusion.ros.play import play
    from gnss_ins_fusion.ros.stack import make_nodes
    bag, nav, params, action, mode = sys.argv[1:6]
    gnss_topic, kind = (('/gnss/observations', 'observations') if mode == 'tight' else
                        ('/gnss/fix', 'fix'))
    nav_arg = ['-p', f'input.nav_file:={nav}'] if nav else []
    rclpy.init(args=['--ros-args', '--params-file', params, '-p', 'use_sim_time:=true',
                     '-p', f'gnss.mode:={mode}', *nav_arg,
                     '-p', 'fusion_node:input.use_gnss_velocity:=false',
                     '-p', 'output.diagnostics_rate:=2.0',
                     '-p', f'integrity_monitor:output.excluded_action:={action}'])
    fusion, monitor = make_nodes(screened=True)
    player = rclpy.create_node('player', use_global_arguments=False)
    watcher = rclpy.create_node('watcher', use_global_arguments=False)
    odom, events, diag, screened = [], [], {}, []
    watcher.create_subscription(Odometry, '/gnss_ins/odometry', odom.append, 1000)
    # count what the node publishes, so that pacing waits for the watcher too (otherwise its
    # queue overflows on a loaded machine and the track has holes)
    odom_sent = [0]
    publish_odom = fusion.pub_odom.publish

    def counted_publish(msg):
        odom_sent[0] += 1
        publish_odom(msg)
    fusion.pub_odom.publish = counted_publish

    def on_event(m):
        events.append({'level': m.level[0], 'message': m.message,
                       **{kv.key: kv.value for kv in m.values}})
    watcher.create_subscription(DiagnosticStatus, '/integrity/events', on_event, 100)

    def on_screened(m):
        table, _ = obs_cloud.obs_table_from_pointcloud2(m)
        ids = obs_table.sat_ids(table)
        flagged = [s for s, f in zip(ids, table['integrity_flags']) if f]
        screened.append({'t': stamps.stamp_to_sec(m.header.stamp), 'sats': ids,
                         'flagged': flagged})
    watcher.create_subscription(PointCloud2, '/gnss/observations_screened', on_screened, 100)
    fixes = []
    watcher.create_subscription(NavSatFix, '/gnss/fix_screened', lambda m: fixes.append(
        {'t': stamps.stamp_to_sec(m.header.stamp), 'status': m.status.status}), 100)

    def on_diag(m):
        for st in m.status:
            if 'integrity_monitor' in st.name:
                diag.update({kv.key: kv.value for kv in st.values}, level=st.level[0])
    watcher.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
    ex = executor(fusion, monitor, player, watcher)
    sent = {'/imu/data': 0, gnss_topic: 0}

    # one message at a time: wait until the nodes took the last one of each topic
    pace = paced(ex, sent, lambda: (
        fusion.inputs.get('imu', 0) < sent['/imu/data']
        or monitor.inputs[kind] < sent[gnss_topic]
        or fusion.inputs.get(kind, 0) < monitor.published[kind]
        or len(odom) < odom_sent[0]))
    spin_while(ex, lambda: not (player.count_subscribers(gnss_topic)
                                and player.count_subscribers('/imu/data')), 5.0, 0.05)
    play(bag, rate=None, topics=('/imu/data', gnss_topic, '/clock'), node=player,
         before_publish=pace)
    spin_for(ex, 1.5, 0.01)
    print('RESULT ' + json.dumps({
        'counters': dict(fusion.engine.counters), 'fusion_inputs': fusion.inputs,
        'monitor_inputs': dict(monitor.inputs), 'monitor': dict(monitor.session.counters),
        'excluded_by_sat': dict(monitor.session.excluded_by_sat), 'sent': sent,
        'events': events, 'diag': diag, 'screened': screened, 'fixes': fixes,
        'odom': len(odom), 'odom_sent': odom_sent[0], 'published': dict(monitor.published),
        'odom_xy': [[o.header.stamp.sec + o.header.stamp.nanosec * 1e-9,
                     o.pose.pose.position.x, o.pose.pose.position.y] for o in odom[::10]],
        'rejected': dict(monitor.rejected), 'fusion_rejected': dict(fusion.rejected)}))
    for n in (fusion, monitor, player, watcher):
        n.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
