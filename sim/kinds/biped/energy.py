"""The walk measured at every integration step: joint work, chatter and an energy account.

Sampling the walk at its control instants is not enough to measure work: an explicit
integrator at its stability limit makes joint velocities alternate sign at every step while
the angles barely move, and a sampler whose period is an even number of steps always sees the
same phase of that chatter (biped_flat once reported 13.7 J a step walked against 7.5 J
planned that way). So Exudyn stores the tree's coordinates and their rates at every step
(sensors kept in memory), the foot spheres' positions follow from those by the model's forward
kinematics (a marker sensor per sphere would evaluate the tree again for each: twice the
walk's time), and the work is summed over every step with the torque the tree's PD and
feed-forward applied in it.

The energy account checks the integration independently of the torques' bookkeeping:
kinetic energy (from Exudyn's own mass matrix at the first and last state) must change by
the motors' signed work, plus gravity's, plus the contact forces' (the penalty law of
`GeneralContact`: stiffness and damping in series, regularised Coulomb friction). A residual of
more than a few per cent of the motors' absolute work means the integration, not the robot,
made or lost the energy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.core.kind import Cell

#: share of sign-alternating velocity increments above which a joint chatters (a smooth
#: signal alternates about a third of the time or less; chatter at the step rate near always)
CHATTER_SHARE = 0.5
#: |residual| / motor work above which the energy account fails
ENERGY_TOLERANCE = 0.05


@dataclass
class Sensors:
    """Sensor numbers of what is stored at every step."""

    q: int
    qd: int


@dataclass
class Trace:
    """The walk at every integration step: times (n,), tree coordinates and rates (n, 20),
    foot-sphere centres (n, 8, 3, left foot first) and their velocities (forward differences:
    the displacement of each step over its length)."""

    t: np.ndarray
    u: np.ndarray
    ud: np.ndarray
    sphere_p: np.ndarray
    sphere_v: np.ndarray


def add_sensors(mbs: Any, node: int) -> Sensors:
    """The tree's coordinates and rates kept in memory at every step (`mbs.Assemble()` after
    this; `ss.solution.sensors.writePeriod` at most the step)."""
    import exudyn as exu
    import exudyn.itemInterface as eii

    ovt = exu.OutputVariableType

    def node_sensor(kind: Any) -> int:
        return mbs.AddSensor(
            eii.SensorNode(
                nodeNumber=node, storeInternal=True, writeToFile=False, outputVariableType=kind
            )
        )

    return Sensors(q=node_sensor(ovt.Coordinates), qd=node_sensor(ovt.Coordinates_t))


def read_trace(mbs: Any, sensors: Sensors, spheres: Callable[[np.ndarray], np.ndarray]) -> Trace:
    """What the sensors stored (one row per step, the first at t = 0); `spheres(u)` gives the
    sphere centres (n, 8, 3) of coordinates u (n, 20)."""
    q = np.asarray(mbs.GetSensorStoredData(sensors.q), float)
    qd = np.asarray(mbs.GetSensorStoredData(sensors.qd), float)
    n = min(len(q), len(qd))
    q, qd = q[:n], qd[:n]
    # a solver run in parts stores each part's first state again: one row per time
    keep = np.concatenate([[True], np.diff(q[:, 0]) > 0]) if n else np.zeros(0, bool)
    q, qd = q[keep], qd[keep]
    n = len(q)
    t, u = q[:, 0], q[:, 1:]
    p = spheres(u)
    v = np.zeros_like(p)
    if n > 1:
        v[:-1] = np.diff(p, axis=0) / np.diff(t)[:, None, None]
        v[-1] = v[-2]
    return Trace(t=t, u=u, ud=qd[:, 1:], sphere_p=p, sphere_v=v)


def joint_torques(
    trace: Trace,
    actions: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    signs: np.ndarray,
    stiffness: np.ndarray,
    damping: np.ndarray,
    control_dt: float,
    n_base: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint angles, rates (n, 14) and the torque the tree applied in each step: feed-forward
    plus PD on the control step's offsets (`actions[k]` = targets, rates, torques, in force
    from t = k * control_dt on)."""
    q = signs * trace.u[:, n_base:]
    qd = signs * trace.ud[:, n_base:]
    k = np.floor(trace.t / control_dt + 1e-9).astype(int)
    k = np.clip(k, 0, len(actions) - 1)
    target = np.array([a[0] for a in actions])[k]
    rates = np.array([a[1] for a in actions])[k]
    ff = np.array([a[2] for a in actions])[k]
    return q, qd, ff + stiffness * (target - q) + damping * (rates - qd)


def joint_work(trace: Trace, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """sum over steps of |tau_i qd_i| h per joint (14,): the lecture's work, at every step."""
    h = np.diff(trace.t)
    return np.sum(np.abs(tau[:-1] * qd[:-1]) * h[:, None], axis=0)


def chatter(qd: np.ndarray) -> np.ndarray:
    """Per joint, the share of steps whose velocity increment changes sign from the last one
    (about 1 when the integration chatters at the step rate)."""
    d = np.diff(qd, axis=0)
    if len(d) < 3:
        return np.zeros(qd.shape[1])
    flips = d[1:] * d[:-1] < 0
    moving = (np.abs(d[1:]) > 1e-9) | (np.abs(d[:-1]) > 1e-9)
    return flips.sum(axis=0) / np.maximum(moving.sum(axis=0), 1)


def contact_forces(
    trace: Trace,
    ground: Any,
    radius: float,
    k_eff: float,
    d_eff: float,
    mu: float,
    zone: float,
) -> np.ndarray:
    """Force of the ground on each sphere at every step (n, 8, 3), GeneralContact's law:
    normal k d - c v_n (not pulling), friction mu F_n against the slip, proportional to the
    slip speed below `zone`."""
    n, m = trace.sphere_p.shape[:2]
    force = np.zeros((n, m, 3))
    pts = trace.sphere_p.reshape(-1, 3)
    vel = trace.sphere_v.reshape(-1, 3)
    pen, normal = ground.contacts(pts, radius)  # the ground's own test: planes, stairs, mesh
    touching = pen > 0
    vn = np.einsum("ij,ij->i", vel, normal)
    fn = np.where(touching, np.maximum(0.0, k_eff * pen - d_eff * vn), 0.0)
    vt = vel - vn[:, None] * normal
    speed = np.linalg.norm(vt, axis=1)
    scale = mu * fn / np.maximum(speed, zone)
    f = fn[:, None] * normal - scale[:, None] * vt
    force[:] = f.reshape(n, m, 3)
    return force


def kinetic_energy(mbs: Any, u: np.ndarray, ud: np.ndarray) -> float:
    """1/2 ud' M(u) ud with Exudyn's mass matrix of the tree (the system is left at u)."""
    import exudyn as exu

    settings = exu.SimulationSettings()
    settings.staticSolver.verboseMode = 0  # no banner
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, settings)
    mbs.systemData.SetODE2Coordinates(u.tolist(), exu.ConfigurationType.Current)
    mbs.systemData.SetODE2Coordinates_t(ud.tolist(), exu.ConfigurationType.Current)
    solver.ComputeMassMatrix(mbs)
    n = len(u)
    M = np.array(solver.GetSystemMassMatrix())[:n, :n]
    return 0.5 * float(ud @ M @ ud)


def energy_account(
    mbs: Any,
    trace: Trace,
    qd: np.ndarray,
    tau: np.ndarray,
    forces: np.ndarray,
    com_z: tuple[float, float],
    mass: float,
    gravity: float,
    external: float = 0.0,
) -> dict[str, float]:
    """Kinetic energy's change against the work of motors, gravity, contacts and `external`
    forces (a push) over the walk (J); `residual` is what none of them explains,
    `residual_share` that over the motors' absolute work."""
    h = np.diff(trace.t)[:, None]
    motor = float(np.sum(tau[:-1] * qd[:-1] * h))
    motor_abs = float(np.sum(np.abs(tau[:-1] * qd[:-1]) * h))
    contact = float(np.sum(np.einsum("nsk,nsk->n", forces[:-1], trace.sphere_v[:-1]) * h[:, 0]))
    grav = -mass * gravity * (com_z[1] - com_z[0])
    k0 = kinetic_energy(mbs, trace.u[0], trace.ud[0])
    k1 = kinetic_energy(mbs, trace.u[-1], trace.ud[-1])
    residual = (k1 - k0) - (motor + grav + contact + external)
    return {
        "kinetic_change": k1 - k0,
        "motor": motor,
        "motor_abs": motor_abs,
        "gravity": grav,
        "external": external,
        "contact": contact,
        "residual": residual,
        "residual_share": abs(residual) / max(motor_abs, 1e-9),
    }


def foot_slip(trace: Trace, forces: np.ndarray, share: float = 0.25) -> float:
    """Mean horizontal speed (m/s) of the spheres that carry at least `share` of the weight
    on their foot: how much the regularised friction lets a loaded foot creep."""
    fz = forces[..., 2]
    per_foot = fz.reshape(len(fz), 2, -1)
    loaded = per_foot >= share * np.maximum(per_foot.sum(axis=2, keepdims=True), 1e-9)
    loaded &= per_foot > 1.0
    v = np.linalg.norm(trace.sphere_v[..., :2], axis=-1).reshape(loaded.shape)
    return float(v[loaded].mean()) if loaded.any() else 0.0


def doubts(summary: dict[str, Any]) -> list[str]:
    """Why a walk's figures cannot be trusted, in words (empty when the integration is sound):
    chatter at the step rate, or an energy account that does not close."""
    why = []
    share = summary.get("chatter_share")
    if share is not None and share > CHATTER_SHARE:
        why.append(
            f"the integration chatters at {summary['chatter_joint']} ({share:.0%} of steps "
            "flip; use verify.integrator=rk44, a smaller step or a larger friction_zone)"
        )
    touching = summary.get("parked_touching")
    if touching:
        why.append(
            f"a foot whose contact was switched off could have touched the ground in "
            f"{touching} control steps (verify.contact_parking=false walks without switching)"
        )
    energy = summary.get("energy")
    if energy is not None and energy["residual_share"] > ENERGY_TOLERANCE:
        why.append(
            f"the energy account is {energy['residual']:+.3g} J off "
            f"({energy['residual_share']:.0%} of the motors' work)"
        )
    return why


def summary_rows(walked: dict[str, Any]) -> list[list[Any]]:
    """The summary's rows on work and energy for a walked solution."""
    rows = []
    done, planned = walked.get("work_per_step"), walked.get("planned_work_per_step")
    if done is not None and planned:
        rows.append(
            [
                "work walked",
                f"{done:.4g} J per step, {done / planned:.2f}x the plan ({planned:.4g})",
            ]
        )
    single = walked.get("cop_vs_zmp_single_support_mean")
    if single is not None:
        top = walked["cop_vs_zmp_single_support_max"]
        rows.append(["CoP vs ZMP, 1 foot", f"{1e3 * single:.1f} mm mean, {1e3 * top:.0f} mm max"])
    push = walked.get("push")
    if push is not None:
        what = f"{push['force']:g} N at {push['at']:g} s for {push['duration']:g} s"
        if push["survived"] is False:
            rows.append(["push", Cell(f"{what}: FELL", True)])
        else:
            rows.append(["push", f"{what}: " + ("survived" if push["survived"] else "not reached")])
    energy = walked.get("energy")
    if energy is not None:
        rows.append(
            [
                "energy account",
                f"{energy['residual']:+.2g} J unexplained ({energy['residual_share']:.1%} of "
                f"{energy['motor_abs']:.3g} J motor work)",
            ]
        )
    return rows
