#!/usr/bin/env python3
"""A simulated FR3 that speaks FCI (franka-sim 1.1.7, MuJoCo) for the workbench's tests.

Builds the workbench's FR3 as MJCF (`assets/fr3/fr3_mjcf.py`, optionally with a table), serves
FCI on 127.0.0.1:PORT (never on other interfaces) without the gripper, with the real robot's
communication constraints (20 lost cycles in a row abort the motion), and logs the true
contact force the robot exerts on the table — MuJoCo's own, read on the physics thread after
every step (franka-sim reports no external wrench) — to a CSV: `time,fx,fy,fz` (s, N, base
axes). Runs in wall-clock real time until SIGTERM or SIGINT.

`--lockstep` ties the physics to the robot's clock: one physics step per state sent. franka-sim
paces its physics to the wall clock on a thread of its own (dropping the steps it misses when
it falls behind), while the clock it reports over FCI counts the states its state thread
sends, nominally one per millisecond: on a loaded machine either falls behind the wall clock on
its own, and the physics' time parts from the time the client sees, which a real robot's does
not. Measured on a loaded 2-core machine: the state thread sent 0.78 states per millisecond
and the physics ran 6.6 s ahead of the reported clock after 22.9 s of it; in lockstep 2 ms at
most. In lockstep the state thread takes franka-sim's own physics iteration (publish the state,
apply the latest torque, step) just before each state goes out, once the client's answer to
the previous state is in (franka-sim's drain gate waits for it): the torque for the state of
cycle k acts from cycle k + 1, as in the free-running server when the answer is in time, and a
state's time is its physics' time however slow the machine.

Usage: sim_server.py --port N --contacts FILE.csv [--table X Y Z SX SY SZ] [--friction MU]
                     [--surface K C] [--preset FILE] [--lockstep]
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--contacts", required=True)
    parser.add_argument("--table", type=float, nargs=6)
    parser.add_argument("--friction", type=float, default=0.3)
    parser.add_argument("--surface", type=float, nargs=2, metavar=("K", "C"))
    parser.add_argument("--preset", help="the arm's drives: a preset file (default: franka)")
    parser.add_argument(
        "--lockstep", action="store_true", help="one physics step per state sent (see above)"
    )
    args = parser.parse_args()

    work = tempfile.mkdtemp(prefix="spg-franka-sim-")
    mjcf = os.path.join(work, "fr3.xml")
    cmd = [sys.executable, os.path.join(ROOT, "assets", "fr3", "fr3_mjcf.py"), mjcf]
    if args.table:
        cmd += ["--table", *map(str, args.table), "--friction", str(args.friction)]
        if args.surface:
            cmd += ["--surface", *map(str, args.surface)]
    if args.preset:
        cmd += ["--preset", args.preset]
    subprocess.run(cmd, check=True)
    os.environ["FR3_MJCF"] = mjcf

    import mujoco
    import numpy as np
    from franka_sim import FrankaSimServer
    from franka_sim import mujoco_franka_sim

    log = open(args.contacts, "w", buffering=1 << 16)
    log.write("time,fx,fy,fz\n")
    force6 = np.zeros(6)
    publish = mujoco_franka_sim.MujocoFrankaSim._read_and_publish_state

    def publish_and_log(self):
        publish(self)
        model, data = self.model, self.data
        table = getattr(self, "_spg_table", None)
        if table is None:
            table = self._spg_table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        total = np.zeros(3)
        for i in range(data.ncon):
            c = data.contact[i]
            if table < 0 or table not in (c.geom1, c.geom2):
                continue
            mujoco.mj_contactForce(model, data, i, force6)
            # The contact frame's rows are its axes in world coordinates, the first the normal
            # from geom1 to geom2; the force is geom1's on geom2.
            on_geom2 = c.frame.reshape(3, 3).T @ force6[:3]
            total += on_geom2 if c.geom2 == table else -on_geom2
        log.write(f"{data.time:.6f},{total[0]:.6f},{total[1]:.6f},{total[2]:.6f}\n")

    mujoco_franka_sim.MujocoFrankaSim._read_and_publish_state = publish_and_log
    if args.lockstep:
        lock_physics_to_states(mujoco, mujoco_franka_sim)

    server = FrankaSimServer(
        host="127.0.0.1",
        port=args.port,
        enable_gripper=False,
        enforce_comm_constraints=True,
    )

    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    try:
        server.start()
    except KeyboardInterrupt:
        pass
    finally:
        try:
            server.stop()
        finally:
            log.close()


def lock_physics_to_states(mujoco, mujoco_franka_sim):
    """One physics step per state sent, taken by the state thread just before the send."""
    import time

    from franka_sim import franka_sim_server

    def idle(self):
        # The physics loop's thread only waits: the state thread steps the model.
        while self.running:
            time.sleep(0.01)

    mujoco_franka_sim.MujocoFrankaSim.run_simulation = idle

    server_class = franka_sim_server.FrankaSimServer
    account = server_class._account_for_communication_cycle

    def step_then_account(self):
        sim = self.physics_sim
        # franka-sim's physics iteration: publish the state, apply the latest torque, step.
        sim._read_and_publish_state()
        sim._apply_control()
        mujoco.mj_step(sim.model, sim.data)
        state = sim.get_robot_state()
        self.robot_state.state.update(
            {f: v for f, v in state.items() if f not in self._server_owned_state_fields}
        )
        self._publish_commanded_pose(state)
        self._publish_elbow(state)
        account(self)

    server_class._account_for_communication_cycle = step_then_account


if __name__ == "__main__":
    main()
