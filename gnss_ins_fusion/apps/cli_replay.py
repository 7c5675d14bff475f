"""
`gnss-ins-fusion replay`: the command, its summary and its metrics files.

The summary is printed and ``--json`` and ``--plot`` are written before the output bag takes
its name (the replay's ``report``): a metrics file that cannot be written (``/dev/full``:
no space left) fails the replay in one line naming the file, and the failed replay removes
the output bag it created, so that the corrected rerun works (`replay_output`).
"""

import json
import pathlib
import sys

from gnss_ins_fusion.apps.cli_params import check_outputs, params_from_args

EXIT_NEVER_NAVIGATED = 3     # replay: the engine never navigated (the reason on stderr)
EXIT_OUTPUT_ENDED = 4        # replay: the output ended before the input (the reason too)
# replay: a truth in the bag shares no epoch with the output (red-team rt16 N11: an IMU on a
# 1970 boot clock, GNSS and truth on UTC: every output stamped 1970, nothing scored, rc 0)
EXIT_NOT_EVALUATED = 5


def cmd_replay(a):
    """
    Replay a bag; exit code 0, 2 (bad input), 3, 4 or 5 (said on stderr).

    2: a missing topic, a bad parameter...; 3: never navigated; 4: the output ended early
    (the last IMU samples went unused); 5: the truth in the bag shares no epoch with the
    output.  Exit codes 3, 4 and 5 come with the reason on stderr (`replay_report.never_navigated`,
    `replay_report.imu_unused`, `replay_report.not_evaluated`).
    """
    from gnss_ins_fusion.drivers.replay import replay
    from gnss_ins_fusion.drivers.replay_report import not_evaluated
    check_outputs(a)
    res = replay(a.in_bag, a.out, params_from_args(a, ('fusion_node',)), progress=not a.quiet,
                 helper=False if a.single_process else None, nav_files=(a.nav or [])[1:],
                 overwrite=a.overwrite, report=lambda res: report(a, res))
    if res.never_navigated:
        print(f'gnss-ins-fusion replay: {res.never_navigated}', file=sys.stderr)
        return EXIT_NEVER_NAVIGATED
    if res.output_ended:
        print(f'gnss-ins-fusion replay: {res.output_ended}', file=sys.stderr)
        return EXIT_OUTPUT_ENDED
    acc = res.position_accuracy
    if acc is not None and not acc['n_epochs']:
        print(f'gnss-ins-fusion replay: {acc["truth"]}: {not_evaluated(acc)}', file=sys.stderr)
        return EXIT_NOT_EVALUATED
    return 0


def write_file(path, what, write):
    """Call ``write()``, which writes ``path``; an OSError names the file (``what``)."""
    try:
        write()
    except OSError as exc:
        raise OSError(f'writing the {what} file {path}: {exc.strerror or exc}') from None
    print(f'wrote {path}')


def report(a, res):
    """Print the summary of the replay result ``res``; write ``--json`` and ``--plot``."""
    from gnss_ins_fusion.analysis import evaluation, metrics_table
    from gnss_ins_fusion.drivers.replay import summary
    from gnss_ins_fusion.drivers.replay_report import report_lines
    doc = summary(res)
    print(f'replayed {res.messages_read} messages in {res.elapsed_s:.1f} s '
          f'({res.imu_samples_per_second:.0f} IMU samples/s)')
    print(f'engine counters: {res.counters}')
    if res.rejected_inputs:
        print(f'rejected inputs: {res.rejected_inputs}')
    if 'distance_travelled_m' in doc:
        print(f'distance travelled {doc["distance_travelled_m"]:.1f} m, largest step between '
              f'0.1 s outputs {doc["largest_output_step_m"]:.2f} m')
    if res.metrics is not None:
        print(metrics_table.format_table(res.metrics))
    print('\n'.join(report_lines(res)))
    if a.json:
        text = json.dumps(doc, indent=2, default=evaluation.json_value)
        write_file(a.json, '--json', lambda: pathlib.Path(a.json).write_text(text))
    if a.plot:
        from gnss_ins_fusion.apps.plots import plot_replay
        write_file(a.plot, '--plot', lambda: plot_replay(res, a.plot))
