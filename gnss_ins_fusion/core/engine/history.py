"""
The engine's history: checkpoints to restart from, and late measurements applied by a replay.

A measurement stamped before the current time but within ``filter.max_delay`` is applied at
its own stamp: every part goes back to the last checkpoint before it (`restore`) and the
samples and measurements logged since are replayed with it in its place
(`gnss_ins_fusion.core.engine.timeline`).
"""

from gnss_ins_fusion.core.engine.timeline import Checkpoint, load_fields, save_fields


class History:
    """Checkpoints of an `InsEngine`'s parts and the replay of late measurements."""

    __slots__ = ('engine',)

    def __init__(self, engine):
        self.engine = engine

    def checkpoint(self):
        """Keep a restart point at the current time (`timeline`)."""
        eng = self.engine
        prop, timeline = eng.propagator, eng.timeline

        def take(n_log):
            return Checkpoint(prop.t, prop.nominal.save(),
                              save_fields(prop, prop.SAVED),
                              save_fields(eng.constraints, eng.constraints.SAVED),
                              save_fields(eng.health, eng.health.SAVED), timeline.cp_t,
                              eng.kf.P.copy(), n_log)
        if timeline.checkpoint(prop.t, take):
            eng.counters['history_overflow'] += 1

    def restart(self):
        """Forget the history before now (the GNSS clock moved, `time_offset`): start it here."""
        timeline = self.engine.timeline
        timeline.clear()
        timeline.cp_t = self.engine.propagator.t
        self.checkpoint()

    def restore(self, cp):
        """Put every part back to the checkpoint ``cp``."""
        eng = self.engine
        prop = eng.propagator
        prop.nominal.load(cp.nominal)
        load_fields(prop, cp.propagator)
        prop.set_q_scale(prop.q_scale)          # G Qc G^T of the restored densities
        load_fields(eng.constraints, cp.constraints)
        load_fields(eng.health, cp.health)
        eng.timeline.cp_t = cp.cp_t
        eng.kf.P = cp.P.copy()
        prop.t = cp.t
        prop.reset_accumulator()

    def apply_late(self, meas):
        """Apply ``meas``, stamped before the current time, by a replay of the history."""
        eng = self.engine
        tm = meas.time
        if tm < eng.startup.t_start:
            # stamped before navigation started (arrived during initialization)
            eng.counters[f'{meas.kind}_before_start'] += 1
            return
        cp = eng.timeline.restart_point(tm, eng.propagator.t)
        if cp is None:
            eng.counters[f'{meas.kind}_too_late'] += 1
            return
        eng.counters['replays'] += 1
        eng.timeline.replay(meas, cp, self.restore, eng.add_imu, eng.add_measurement)
