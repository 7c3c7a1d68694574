r"""The MuJoCo plant: the same robot on MuJoCo's soft floor, a second, independent contact engine.

The model is built from the robot's Pinocchio model, body by body: a MuJoCo body
per Pinocchio joint, at that joint's placement in its parent, with that joint's
inertia (mass, COM and full rotational inertia about the COM, in the joint
frame) and its degrees of freedom (the root's PX–PZ–RY composite becomes a slide
along x, a slide along z and a hinge about y, in that order; every other joint a
hinge or slide about its own axis). Both libraries order the tree depth-first,
children in index order, so MuJoCo's qpos and qvel are Pinocchio's q and v, and
its mass matrix and bias forces are Pinocchio's (``crba``, ``nonLinearEffects``)
to rounding. Gravity is the model's. No joint limits, damping, armature or
friction loss: the frictional plant has none either.

Each contact point (:func:`~bipedctl.plant.interface.contact_points`) is a sphere
of radius r *centred on the point*, and the floor is the plane z = −r: the gap
MuJoCo measures between them, (z_p − r) − (−r), is the point's height z_p whatever
the foot's orientation, so a point touches and lifts where the frictional plant's
does. The force acts at the sphere's lowest point, r below the point (and a
sticking sphere rolls: r·Δφ along the floor as its foot turns by Δφ); the 1 mm
default keeps both below a millimetre. Spheres touch the floor only, never each
other.

One plant step of length dt (any dt: the simulator splits steps at events) is n
MuJoCo steps (``mj_step``, semi-implicit Euler, the frictional plant's scheme) of
h = dt/n, n the fewest with h ≤ ``max_substep_s``, with τ held:

.. math::

    M\,a = τ - n(q, v) + J_c^T f, \qquad v \leftarrow v + h\,a, \qquad q \leftarrow q + h\,v,

f the contact forces [N] of MuJoCo's convex soft-contact model: within the
elliptic friction cone |f_t| ≤ μ f_n (Coulomb's), the forces that bring the
contacts' accelerations closest, in the metric of a regularisation R, to the
reference acceleration of a spring-damper on each penetration r (time constant
t_c and damping ratio ζ: the ``solref``; the impedance d(r) ∈ (0, 1), the
``solimp``, is the share of the constraint that is hard):

.. math:: a_{ref} = -\frac{2}{d_{max}\,t_c}\,\dot r - \frac{d(r)}{d_{max}^2\,t_c^2\,ζ^2}\,r .

The recorded forces and moments are their means over the n steps (λ/dt, as the
frictional plant's). MuJoCo's Newton solver minimises the convex problem,
warm-started from the last step's accelerations.

Soft by design, so unlike the frictional plant: a standing robot sinks (1.3–2 µm
with the defaults), a loaded point that should stick creeps (1 µm/s under the
standing seed robot, 0.08 µm/s under a block pushed at half its friction limit:
MuJoCo's friction is a function of the slip velocity), an impact takes a few t_c
(a block's corner landing at v went 0.4–0.5 v·t_c deep; the reference
spring-damper alone, v·t_c/e), and, the convex model's known artefact, a sliding
contact drifts apart a little (a block sliding at 0.6 m/s rose 0.3 mm, at 2.5 m/s
2 mm).
What it cannot do otherwise: what the frictional plant cannot (a ground other
than z = 0, anisotropic friction, contact anywhere but the declared points).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from types import ModuleType

import numpy as np
import pinocchio as pin

from bipedctl.errors import BipedctlError, ConfigurationError, URDFError
from bipedctl.model import SIDES, Robot
from bipedctl.plant.interface import (
    DEFAULT_FRICTION_COEFFICIENT,
    ContactPoint,
    ContactStatus,
    Plant,
    PlantOptions,
    SolverRecord,
    plant_settings,
)

try:  # the plant is optional (bipedctl[mujoco]): require_mujoco() says how to get it
    import mujoco
except ImportError as _exc:
    _IMPORT_ERROR: ImportError | None = _exc
else:
    _IMPORT_ERROR = None

_STICK = int(ContactStatus.STICK)
#: Smallest principal moment of inertia given to MuJoCo [kg·m²] (it needs > 1e-15): the
#: mass matrix then differs from Pinocchio's by at most this where a URDF has a point mass.
MIN_INERTIA_KGM2 = 1e-14
#: The axis (in the joint frame) of a Pinocchio RX/RY/RZ or PX/PY/PZ joint, by its letter.
_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


class MujocoPlantError(BipedctlError):
    """The MuJoCo plant cannot be built or stepped (not installed, a joint it cannot model)."""


def require_mujoco() -> ModuleType:
    """The ``mujoco`` module, or an error saying how to install it.

    Raises:
        MujocoPlantError: MuJoCo is not installed (or its import failed).
    """
    if _IMPORT_ERROR is not None:
        raise MujocoPlantError(
            f"the MuJoCo plant needs the Python package 'mujoco', which cannot be imported"
            f" ({_IMPORT_ERROR})",
            'pip install "bipedctl[mujoco]" (MuJoCo >= 3.3), or use plant.contact = "frictional"',
        ) from _IMPORT_ERROR
    return mujoco


@dataclass(frozen=True)
class MujocoSettings:
    """MuJoCo's contact and solver settings, each with the reason for its default.

    ``friction_coefficient`` is ``plant.friction_coefficient``; every other field is a
    key of ``[plant.settings]`` in a scenario with ``plant.contact = "mujoco"``.

    Attributes:
        friction_coefficient: Coulomb μ of every contact (the floor's and the
            spheres' are both set to it; MuJoCo takes the larger).
        cone: "elliptic" (|f_t| ≤ μ f_n, Coulomb's cone) or "pyramidal" (MuJoCo's
            own default; in the plane the same bound, reached through four edge
            forces).
        impratio: Ratio of the friction rows' impedance to the normal row's
            (elliptic cone only) [-]. 100: a loaded point's creep is a hundredth
            of MuJoCo's default 1's (1 µm/s against 100 µm/s under the standing
            seed robot, measured), with no more solver iterations.
        timeconst_s: ``solref[0]``, the contact spring-damper's time constant t_c
            [s]. 2 ms, eight MuJoCo steps: sinking and creep grow as t_c², and
            MuJoCo's default 20 ms lets the standing seed robot sink 0.18 mm
            (measured); at two steps, the least MuJoCo allows (it raises t_c to
            2h), a sliding contact lifts off (a block sliding at 3 μmg rises
            2.5 cm and accelerates 9 % off, measured).
        dampratio: ``solref[1]``, the damping ratio ζ [-]. 1 (MuJoCo's default):
            critically damped, an inelastic impact (at 0.5 the feet bounce: the
            open-loop agreement with the frictional plant got ten times worse
            around touchdowns).
        impedance_min: ``solimp[0]``, the impedance d at zero penetration [-].
        impedance_max: ``solimp[1]``, d at a penetration of ``impedance_width_m``
            and beyond [-]. 0.99 and 0.999 (MuJoCo's: 0.9, 0.95): the standing seed
            robot sinks 2 µm, not 20 µm. Closer to 1 (0.999, 0.9999) it sinks
            0.2 µm, but the agreement with the frictional plant does not improve.
        impedance_width_m: ``solimp[2]``, the penetration over which d rises from
            its minimum to its maximum [m]. 1 mm (MuJoCo's default).
        impedance_midpoint: ``solimp[3]``, midpoint of that rise [-] (MuJoCo's 0.5).
        impedance_power: ``solimp[4]``, power of that rise [-] (MuJoCo's 2).
        solver: "newton" (MuJoCo's default: it converges in a step or two from
            the warm start), "cg" or "pgs" (no change in the agreement, measured).
        iterations: Solver iteration limit per MuJoCo step (MuJoCo's default 100;
            a step that reaches it is counted in ``unconverged_steps``).
        tolerance: Solver tolerance on the relative cost improvement [-] (MuJoCo's
            default 1e-8; at 1e-10 the standing robot's forces change by 1e-10 of
            its weight).
        geom_radius_m: Radius r of each contact point's sphere [m]. 1 mm: the
            force's lever and a rolling foot's drift are of order r; 0.1 mm and
            5 mm changed the agreement by at most 0.25 mrad (measured).
        slip_speed_mps: A loaded point whose contact slides faster than this at
            the end of the step is SLIP, else STICK [m/s] (the frictional plant's
            1e-4 m/s).
        max_substep_s: Longest MuJoCo step h [s]. 0.25 ms, four per 1 ms plant
            step: with t_c fixed, a longer h makes sliding contacts lift off (at
            1 ms a block pushed at 1.5 μmg accelerates 7 % off, at 0.25 ms 1 %).
    """

    friction_coefficient: float = DEFAULT_FRICTION_COEFFICIENT
    cone: str = "elliptic"
    impratio: float = 100.0
    timeconst_s: float = 0.002
    dampratio: float = 1.0
    impedance_min: float = 0.99
    impedance_max: float = 0.999
    impedance_width_m: float = 0.001
    impedance_midpoint: float = 0.5
    impedance_power: float = 2.0
    solver: str = "newton"
    iterations: int = 100
    tolerance: float = 1e-8
    geom_radius_m: float = 0.001
    slip_speed_mps: float = 1e-4
    max_substep_s: float = 2.5e-4

    @property
    def solref(self) -> tuple[float, float]:
        """MuJoCo's ``solref`` (time constant [s], damping ratio)."""
        return (self.timeconst_s, self.dampratio)

    @property
    def solimp(self) -> tuple[float, float, float, float, float]:
        """MuJoCo's ``solimp`` (d_min, d_max, width [m], midpoint, power)."""
        return (self.impedance_min, self.impedance_max, self.impedance_width_m,
                self.impedance_midpoint, self.impedance_power)  # fmt: skip

    def check(self) -> None:
        """Raise if a setting is out of its range.

        Raises:
            ConfigurationError: Naming the setting and its range.
        """
        mu = self.friction_coefficient
        if not (np.isfinite(mu) and mu >= 0):
            raise ConfigurationError(
                f"friction coefficient {mu} is not a number >= 0",
                "set plant.friction_coefficient to e.g. 0.7 (rubber on concrete ~0.6-0.9)",
            )
        choices = {"cone": ("elliptic", "pyramidal"), "solver": ("newton", "cg", "pgs")}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ConfigurationError(
                    f"MuJoCo {name} {getattr(self, name)!r} is not one of {allowed}",
                    f"set {name} to one of {', '.join(allowed)}",
                )
        positive = ("impratio", "timeconst_s", "dampratio", "impedance_width_m",
                    "impedance_power", "tolerance", "geom_radius_m", "max_substep_s")  # fmt: skip
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigurationError(
                    f"MuJoCo setting {name} = {getattr(self, name)} is not > 0",
                    f"give {name} a positive value (default {getattr(MujocoSettings, name)})",
                )
        impedances = (self.impedance_min, self.impedance_max, self.impedance_midpoint)
        if not all(0 < d < 1 for d in impedances) or self.iterations < 1:
            raise ConfigurationError(
                f"MuJoCo impedances {impedances} or iterations {self.iterations} out of range",
                "keep impedance_min, impedance_max and impedance_midpoint in (0, 1) and"
                " iterations >= 1",
            )


def _dofs(joint: pin.JointModel) -> list[tuple[str, tuple[float, ...]]]:
    """(MuJoCo joint type "slide" or "hinge", axis in the joint frame) of each dof of ``joint``.

    Raises:
        URDFError: A joint that is not revolute or prismatic about one axis (or a
            composite of such joints at one origin, the planar root).
    """
    name = joint.shortname()
    if name == "JointModelComposite":
        composite = joint.extract()
        if any(not placement.isIdentity() for placement in composite.jointPlacements):
            raise URDFError(
                "a composite joint with offsets between its parts has no MuJoCo body",
                "use the planar root (bipedctl.model.robot.planar_root_joint)",
            )
        return [dof for part in composite.joints for dof in _dofs(part)]
    kinds = {"R": "hinge", "P": "slide"}
    if name in {f"JointModel{k}{a}" for k in kinds for a in _AXES}:
        return [(kinds[name[10]], _AXES[name[11]])]
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        return [(kinds[name[10]], tuple(joint.extract().axis))]
    raise URDFError(
        f"joint type {name} has no MuJoCo counterpart in the MuJoCo plant",
        "model the joint as revolute or prismatic about one axis, or use the frictional plant",
    )


def _positive_definite(inertia_kgm2: np.ndarray) -> np.ndarray:
    """``inertia_kgm2`` with its principal moments raised to at least MIN_INERTIA_KGM2.

    MuJoCo rejects a body whose rotational inertia has a principal moment at or below
    1e-15 kg·m²; Pinocchio takes a point mass. (iCub's right shank is one: its URDF in
    example-robot-data 6 gives it 0, its left twin 1e-3 kg·m².)
    """
    moments, axes = np.linalg.eigh(inertia_kgm2)
    if moments.min() >= MIN_INERTIA_KGM2:
        return inertia_kgm2
    return (axes * np.maximum(moments, MIN_INERTIA_KGM2)).dot(axes.T)


def _build_spec(
    model: pin.Model, points: Sequence[ContactPoint], settings: MujocoSettings
) -> mujoco.MjSpec:
    """The MjSpec of ``model`` (see the module docstring) with a sphere per contact point."""
    spec = mujoco.MjSpec()
    # The inertias are Pinocchio's, never recomputed from geoms, balanced or bounded.
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.balanceinertia = False
    spec.compiler.autolimits = False
    option = spec.option
    option.gravity = np.asarray(model.gravity.linear)
    option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    option.cone = getattr(mujoco.mjtCone, f"mjCONE_{settings.cone.upper()}")
    option.impratio = settings.impratio
    option.solver = getattr(mujoco.mjtSolver, f"mjSOL_{settings.solver.upper()}")
    option.iterations = settings.iterations
    option.tolerance = settings.tolerance
    option.jacobian = mujoco.mjtJacobian.mjJAC_DENSE  # a dozen dofs: dense is the fast path
    contact = {
        "condim": 3,  # normal and tangential friction: no torsional or rolling friction
        "friction": [settings.friction_coefficient, 0.0, 0.0],
        "solref": list(settings.solref),
        "solimp": list(settings.solimp),
    }
    radius = settings.geom_radius_m
    # Spheres touch only the floor (contype 1 never meets conaffinity 0: no self-contact).
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
        pos=[0.0, 0.0, -radius], contype=0, conaffinity=1, **contact,
    )  # fmt: skip
    bodies = {0: spec.worldbody}
    for j in range(1, model.njoints):
        placement, inertia = model.jointPlacements[j], model.inertias[j]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(placement.rotation).ravel())
        body = bodies[model.parents[j]].add_body(
            name=model.names[j], pos=placement.translation, quat=quat
        )
        rotational = _positive_definite(inertia.inertia)
        body.mass = inertia.mass
        body.ipos = inertia.lever
        body.fullinertia = [rotational[0, 0], rotational[1, 1], rotational[2, 2],
                            rotational[0, 1], rotational[0, 2], rotational[1, 2]]  # fmt: skip
        body.explicitinertial = True
        for k, (kind, axis) in enumerate(_dofs(model.joints[j])):
            body.add_joint(
                name=f"{model.names[j]}_{k}",
                type=getattr(mujoco.mjtJoint, f"mjJNT_{kind.upper()}"),
                axis=list(axis),
            )
        bodies[j] = body
    for point in points:
        bodies[point.joint_id].add_geom(
            name=point.name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0.0, 0.0],
            pos=point.placement.translation, contype=1, conaffinity=0, **contact,
        )  # fmt: skip
    return spec


class MujocoContacts:
    """MuJoCo's soft floor under any Pinocchio model: the model rebuilt in MuJoCo, stepped.

    After each :meth:`step`: :attr:`point_forces_N` (world x, z per point [N], on
    the body, the mean over the step), :attr:`point_moments_Nm` (the mean moment
    about +y of each point's force about its joint's origin [N·m]) and
    :attr:`point_status` (:class:`ContactStatus` codes: OPEN without normal force
    over the step, else SLIP if the contact slides faster than ``slip_speed_mps``
    at the step's end, else STICK). Over all steps: :attr:`steps`, and
    :attr:`unconverged_steps`, the MuJoCo steps that hit the iteration limit.

    Args:
        model: The Pinocchio model (read once: a changed model needs a new instance).
        points: Contact points (joint and placement of each).
        settings: Friction coefficient and MuJoCo's contact and solver settings.

    Raises:
        MujocoPlantError: MuJoCo is not installed, or cannot compile the model.
        ConfigurationError: A setting out of range.
        URDFError: A joint MuJoCo's bodies cannot reproduce.
    """

    def __init__(
        self,
        model: pin.Model,
        points: Sequence[ContactPoint],
        settings: MujocoSettings | None = None,
    ) -> None:
        """Build and compile the MuJoCo model of ``model`` with a sphere per point."""
        require_mujoco()
        self.settings = settings or MujocoSettings()
        self.settings.check()
        self.points = tuple(points)
        try:
            self.mj_model = _build_spec(model, self.points, self.settings).compile()
        except ValueError as exc:
            raise MujocoPlantError(
                f"MuJoCo cannot compile model '{model.name}': {exc}",
                "give every moving body a positive mass and a physical inertia (URDF <inertial>)",
            ) from exc
        self.mj_data = mujoco.MjData(self.mj_model)
        #: Point row of each sphere's geom id, and the MuJoCo body of each point's joint.
        self._point_of_geom = {
            self.mj_model.geom(p.name).id: row for row, p in enumerate(self.points)
        }
        self._body_of_point = [self.mj_model.body(model.names[p.joint_id]).id for p in self.points]
        self._force6 = np.zeros(6)
        self._jacobian = np.zeros((3, self.mj_model.nv))
        self._bad_qacc = mujoco.mjtWarning.mjWARN_BADQACC
        self.point_forces_N = np.zeros((len(self.points), 2))
        self.point_moments_Nm = np.zeros(len(self.points))
        self.point_status = np.zeros(len(self.points), dtype=np.int8)
        self.steps = 0
        self.unconverged_steps = 0

    def carry_from(self, other: MujocoContacts) -> None:
        """Continue from ``other`` (the same points on a changed model): warm start, counters."""
        self.mj_data.qacc_warmstart[:] = other.mj_data.qacc_warmstart
        self.steps, self.unconverged_steps = other.steps, other.unconverged_steps

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q⁺, v⁺) after dt_s: ``mj_step`` n times by dt_s/n, n the fewest within max_substep_s.

        τ is ``qfrc_applied``, held over the step; the forces and moments recorded
        are their means over the n MuJoCo steps.

        Raises:
            MujocoPlantError: MuJoCo's accelerations were not finite (it would
                silently reset the state).
        """
        model, data = self.mj_model, self.mj_data
        count = max(1, math.ceil(dt_s / self.settings.max_substep_s * (1.0 - 1e-12)))
        model.opt.timestep = dt_s / count
        data.qpos[:] = q
        data.qvel[:] = v
        data.qfrc_applied[:] = tau
        bad_before = data.warning[self._bad_qacc].number
        # Per point: Σ f_x, Σ f_z and Σ moment about its joint over the MuJoCo steps.
        sums = [[0.0, 0.0, 0.0] for _ in self.points]
        touched: dict[int, list[float]] = {}  # where each point last touched
        for _ in range(count):
            mujoco.mj_step(model, data)
            self.unconverged_steps += int(data.solver_niter[0] >= self.settings.iterations)
            self._add_contacts(sums, touched)
        if data.warning[self._bad_qacc].number != bad_before:
            raise MujocoPlantError(
                f"MuJoCo's accelerations are not finite stepping from q ="
                f" {np.round(q, 4).tolist()} over {dt_s:g} s",
                "check τ and the state for NaN or huge values; or shorten MuJoCo's steps"
                " (MujocoSettings.max_substep_s)",
            )
        self.steps += 1
        means = np.array(sums) / count
        self.point_forces_N, self.point_moments_Nm = means[:, :2], means[:, 2]
        v_next = data.qvel.copy()
        self._classify(v_next, touched)
        return data.qpos.copy(), v_next

    def _add_contacts(self, sums: list[list[float]], touched: dict[int, list[float]]) -> None:
        """Add one MuJoCo step's contact forces (x, z) and moments about the joints to ``sums``.

        MuJoCo's contact arrays after ``mj_step`` are those of the step's start, the
        forces those applied over it. A few contacts: plain floats beat NumPy here.
        """
        model, data = self.mj_model, self.mj_data
        count = data.ncon
        if not count:
            return
        contact = data.contact
        # geom1 is the floor: MuJoCo orders a pair by geom type, the plane first.
        geoms, frames, positions = (contact.geom[:, 1].tolist(), contact.frame.tolist(),
                                    contact.pos.tolist())  # fmt: skip
        origins = data.xpos.tolist()
        force = self._force6
        for k in range(count):
            row = self._point_of_geom[geoms[k]]
            mujoco.mj_contactForce(model, data, k, force)  # geom1's on geom2, contact frame
            normal, tangent, binormal = force[:3].tolist()
            frame = frames[k]  # rows: normal, tangent, binormal
            f_x = normal * frame[0] + tangent * frame[3] + binormal * frame[6]
            f_z = normal * frame[2] + tangent * frame[5] + binormal * frame[8]
            x, _, z = positions[k]
            x_joint, _, z_joint = origins[self._body_of_point[row]]
            total = sums[row]
            total[0] += f_x
            total[1] += f_z
            total[2] += (z - z_joint) * f_x - (x - x_joint) * f_z
            touched[row] = positions[k]

    def _classify(self, v_next: np.ndarray, touched: dict[int, list[float]]) -> None:
        """Each point's status: loaded over the step, then sliding at its end or not."""
        status = np.zeros(len(self.points), dtype=np.int8)
        jacobian, slip2 = self._jacobian, self.settings.slip_speed_mps**2
        for row, position in touched.items():
            if self.point_forces_N[row, 1] <= 0.0:
                continue
            # The floor's tangent plane is x-y: the contact point's (ẋ, ẏ) is its slip.
            mujoco.mj_jac(self.mj_model, self.mj_data, jacobian, None,
                          np.array(position), self._body_of_point[row])  # fmt: skip
            slip = jacobian[:2].dot(v_next)
            status[row] = _STICK + int(slip.dot(slip) > slip2)
        self.point_status = status


class MujocoPlant(Plant):
    """The robot on MuJoCo's soft floor: :class:`MujocoContacts` at every contact point.

    After each :meth:`step`, :attr:`point_forces_N` and :attr:`point_status` are the
    contacts' (see :class:`MujocoContacts`); :attr:`contacts` has the rest.

    Args:
        robot: The plant robot (true parameters).
        settings: Friction coefficient and MuJoCo's contact and solver settings.

    Raises:
        MujocoPlantError: MuJoCo is not installed, or cannot compile the robot.
        ConfigurationError: A setting out of range.
        URDFError: A joint MuJoCo's bodies cannot reproduce.
    """

    holds_feet = False

    def __init__(self, robot: Robot, settings: MujocoSettings | None = None) -> None:
        """Build and compile the MuJoCo model of ``robot``."""
        require_mujoco()
        super().__init__(robot)
        self.contacts = MujocoContacts(self.model, self.points, settings)
        self.settings = self.contacts.settings
        #: Sums each sole's points (those on its ankle) into its foot's moment: 2 × P.
        ankles = [robot.leg(side).ankle_joint_id for side in SIDES]
        self._sole_of_point = np.array(
            [[float(p.joint_id == ankle) for p in self.points] for ankle in ankles]
        )

    @classmethod
    def settings_from(cls, options: PlantOptions) -> MujocoSettings:
        """μ from ``[plant]``, MuJoCo's settings from ``[plant.settings]``, checked."""
        require_mujoco()
        settings = plant_settings(
            MujocoSettings, options, friction_coefficient=options.friction_coefficient
        )
        settings.check()
        return settings

    @classmethod
    def build(cls, robot: Robot, options: PlantOptions) -> MujocoPlant:
        """The MuJoCo plant of ``robot`` with the scenario's μ and MuJoCo settings."""
        return cls(robot, cls.settings_from(options))

    @property
    def backend(self) -> str:
        """MuJoCo's engine steps this plant, whichever path the rest of the run takes."""
        return "mujoco"

    def solver_record(self) -> SolverRecord:
        """MuJoCo steps taken and those that reached the iteration limit.

        MuJoCo's tolerance is on its cost's relative improvement, not an impulse:
        ``worst_residual`` and ``tolerance_Ns`` are None.
        """
        return SolverRecord(self.contacts.steps, self.contacts.unconverged_steps, None, None)

    def with_robot(self, robot: Robot) -> MujocoPlant:
        """The same contact model on a changed robot, warm-started from this one."""
        plant = type(self)(robot, self.settings)
        plant.contacts.carry_from(self.contacts)
        return plant

    # -- the phase machine's view: contacts are not its to decide ---------------------

    def hold(self, q: np.ndarray, sides: Iterable[str]) -> None:
        """Nothing: a foot on the ground stays there as long as the contact model says."""

    def touch_down(
        self, q: np.ndarray, v: np.ndarray, sides: Iterable[str]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Nothing: the impact happens inside :meth:`step` (zero impulses here)."""
        return v, np.zeros((2, 2))

    def lift(self, side: str) -> None:
        """Nothing: a foot leaves the ground when the contact model lets it."""

    # -- the contact model -----------------------------------------------------------

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One plant step of the contacts; their forces and status in the point arrays.

        Raises:
            MujocoPlantError: MuJoCo's accelerations were not finite.
        """
        q_next, v_next = self.contacts.step(q, v, tau, dt_s)
        self.point_forces_N = self.contacts.point_forces_N
        self.point_status = self.contacts.point_status
        return q_next, v_next

    def foot_moments_Nm(self) -> np.ndarray:
        """Ground moment on each foot about its ankle over the last step [N·m].

        Σ over the sole's contacts of (r_c − r_ankle) × f (y component), r_c where
        MuJoCo applies the force (the sphere's lowest point); zero for a point foot.
        """
        return self._sole_of_point.dot(self.contacts.point_moments_Nm)
