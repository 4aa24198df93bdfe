"""Any single-platform cable robot: its geometry, its rigid platform and its tension limits, from
numbers (`GenericRobot`, the scenario files' `geometry: !GenericRobot {…}`) or from CASPR's model
files (`from_caspr`).

A robot of m cables is the geometry of `c4drake.model.geometry.CableRobotGeometry` (frame anchors a_k,
platform points b_k relative to the reference point P) with the platform's mass m, centre of
mass c (platform frame, relative to P), inertia I about the CoM (platform frame) and the
tension limits t_min,k ≤ T_k ≤ t_max,k. Statics (paper eq. 3 about P): J T = w with
w = −[m g ; (R c) × m g] (`CableRobot.gravity_wrench`).

(No `from __future__ import annotations`: `yaml_load_typed` reads `GenericRobot`'s field types.)
"""

import dataclasses
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import Optional

import numpy as np

from c4drake.errors import InputError
from c4drake.model.geometry import CableRobotGeometry
from c4drake.model.rigid_body import inertia_matrix
from c4drake.model.tensions import check_bounds
from c4drake.model.wrench import GRAVITY, required_wrench
from c4drake.validation import positive_number, read_text, vector3


@dataclasses.dataclass(frozen=True)
class CableRobot:
    """A cable robot with one rigid platform: `geometry` (a `CableRobotGeometry`), `mass` (kg),
    `com` (m, platform frame, relative to P), `inertia` (3 × 3, kg·m², about the CoM, platform
    frame), `t_min`, `t_max` (N, one per cable) and a `name`."""

    geometry: CableRobotGeometry
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    t_min: np.ndarray
    t_max: np.ndarray
    name: str = ""

    def gravity_wrench(self, R=None, g: float = GRAVITY) -> np.ndarray:
        """w of J T = w (eq. 3) that holds the platform against gravity at orientation R
        (default level): −[m g ; (R c) × m g], moments about the reference point P."""
        c = self.com if R is None else np.asarray(R, dtype=float) @ self.com
        return required_wrench(self.mass, c, g=g)


def make_robot(anchors, attachments, mass, com, inertia, t_min, t_max, names=None,
               name: str = "", where: str = "") -> CableRobot:
    """A `CableRobot` from numbers, each checked (InputError naming `where` + the field)."""
    points = []
    for field, value in (("anchors", anchors), ("attachments", attachments)):
        try:
            array = np.array(value, dtype=float)
        except (TypeError, ValueError):
            array = np.empty(0)
        if array.ndim != 2 or array.shape[1] != 3 or not np.all(np.isfinite(array)):
            raise InputError(f"{where}{field} = {value!r}: must be a list of [x, y, z] points "
                             "(m), finite, one per cable")
        points.append(array)
    if len(points[0]) != len(points[1]):
        raise InputError(f"{where}attachments: {len(points[1])} points for {len(points[0])} "
                         "anchors; must be one per cable")
    if names is not None and (len(names) != len(points[0]) or len(set(map(str, names)))
                              != len(names)):
        raise InputError(f"{where}names = {names!r}: must be {len(points[0])} distinct names, "
                         "one per cable")
    geometry = CableRobotGeometry(*points, None if names is None else [str(n) for n in names])
    m = geometry.num_cables
    if m < 6:
        raise InputError(f"{where}anchors: {m} cables; a platform with six degrees of freedom "
                         "needs at least 6")
    mass = positive_number(mass, f"{where}mass", "kg")
    com = vector3(com, f"{where}com")
    inertia = inertia_matrix(inertia, f"{where}inertia")
    try:
        t_min, t_max = check_bounds(t_min, t_max, m)
    except InputError as error:
        raise InputError(f"{where}{error}") from None
    for value in (com, inertia, t_min, t_max):
        value.flags.writeable = False
    return CableRobot(geometry, mass, com, inertia, t_min, t_max, name)


def _numbers(element, tag: str, count: int, where: str) -> np.ndarray:
    """The `count` numbers of the child `tag` of `element` (InputError naming it)."""
    child = element.find(tag)
    text = None if child is None else child.text
    try:
        values = np.array([float(v) for v in (text or "").split()])
    except ValueError:
        values = np.empty(0)
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise InputError(f"{where}: <{tag}> = {text!r}: must be {count} finite numbers")
    return values


def _parse(path, what: str):
    text = read_text(path, what, "XML")
    try:
        return ElementTree.fromstring(text.encode("utf-8"))
    except ElementTree.ParseError as error:
        line, column = error.position
        raise InputError(f"{path}:{line}:{column + 1}: not well-formed XML ({what})") from None


#: The inertia entries of CASPR's <inertia>, as CASPR assembles the matrix from them.
_INERTIA = (("Ixx", "Ixy", "Ixz"), ("Ixy", "Iyy", "Iyz"), ("Ixz", "Iyz", "Izz"))


def _read_platform(path):
    """(name, mass, com, inertia) of the one `link_rigid` with a spatial joint in a CASPR
    bodies file."""
    root = _parse(path, "CASPR bodies file")
    links = root.find("links")
    elements = [] if links is None else list(links)
    if root.tag != "bodies_system" or not elements:
        raise InputError(f"{path}: must be a CASPR bodies file (<bodies_system><links>"
                         "<link_rigid …>)")
    if len(elements) != 1:
        raise InputError(f"{path}: <links> has {len(elements)} links; only single-body models "
                         "(one <link_rigid> with a spatial joint) are supported")
    link = elements[0]
    where = f"{path}: <{link.tag} num={link.get('num')!r}>"
    if link.tag != "link_rigid":
        raise InputError(f"{where}: unsupported link type; only <link_rigid> is supported")
    joint = link.find("joint")
    kind = "" if joint is None else joint.get("type", "")
    if not kind.startswith("SPATIAL"):
        raise InputError(f"{where}: <joint type={kind!r}>: unsupported; only a spatial joint "
                         "(SPATIAL_…, six degrees of freedom) is supported")
    physical = link.find("physical")
    if physical is None:
        raise InputError(f"{where}: has no <physical>")
    mass = _numbers(physical, "mass", 1, where)[0]
    com = _numbers(physical, "com_location", 3, where)
    inertia_element = physical.find("inertia")
    if inertia_element is None or inertia_element.get("ref", "com") != "com":
        ref = None if inertia_element is None else inertia_element.get("ref")
        raise InputError(f"{where}: <inertia ref={ref!r}>: must be given about the CoM "
                         "(ref=\"com\")")
    inertia = np.array([[_numbers(inertia_element, tag, 1, f"{where} <inertia>")[0]
                         for tag in row] for row in _INERTIA])
    inertia = inertia_matrix(inertia.tolist(), f"{where} <inertia>")
    return link.get("name", ""), mass, com, inertia


def _read_cables(path, cable_set, com):
    """(names, anchors, attachments relative to P, t_min, t_max) of one cable set of a CASPR
    cables file (`cable_set` None: its default_cable_set)."""
    root = _parse(path, "CASPR cables file")
    if root.tag != "cables":
        raise InputError(f"{path}: must be a CASPR cables file (<cables><cable_set …>)")
    sets = {s.get("id"): s for s in root.findall("cable_set")}
    wanted = root.get("default_cable_set") if cable_set is None else cable_set
    if wanted not in sets:
        raise InputError(f"cable_set = {wanted!r}: {path} has the cable sets "
                         f"{', '.join(map(repr, sets)) or 'none'}")
    names, anchors, attachments, t_min, t_max = [], [], [], [], []
    for k, cable in enumerate(sets[wanted]):
        where = f"{path}: cable set {wanted!r}, <{cable.tag} name={cable.get('name')!r}>"
        if cable.tag != "cable_ideal":
            raise InputError(f"{where}: unsupported cable type; only <cable_ideal> is supported")
        properties = cable.find("properties")
        if properties is None:
            raise InputError(f"{where}: has no <properties> (force_min, force_max)")
        t_min.append(_numbers(properties, "force_min", 1, where)[0])
        t_max.append(_numbers(properties, "force_max", 1, where)[0])
        points = cable.findall("attachments/attachment")
        if len(points) != 2:
            raise InputError(f"{where}: has {len(points)} attachments; only a cable with two "
                             "(frame, link 1) is supported")
        by_link = {}
        for point in points:
            link = (point.findtext("link") or "").strip()
            by_link[link] = _numbers(point, "location", 3, f"{where} <attachment>")
        if set(by_link) != {"0", "1"}:
            raise InputError(f"{where}: attachments on links {sorted(by_link)}; must be one on "
                             "link 0 (the frame) and one on link 1 (the platform)")
        reference = cable.get("attachment_reference", "joint")
        if reference not in ("joint", "com"):
            raise InputError(f"{where}: attachment_reference = {reference!r}: must be 'joint' "
                             "or 'com'")
        anchors.append(by_link["0"])
        attachments.append(by_link["1"] + (com if reference == "com" else 0.0))
        names.append(cable.get("name", str(k + 1)))
    if not names:
        raise InputError(f"{path}: cable set {wanted!r} has no cables")
    return names, anchors, attachments, t_min, t_max


def from_caspr(bodies_xml, cables_xml, cable_set: Optional[str] = None) -> CableRobot:
    """The robot of a CASPR single-rigid-body spatial model: `bodies_xml` (one `link_rigid` with
    a SPATIAL joint: mass, com_location, inertia about the CoM) and `cables_xml` (`cable_ideal`s
    with one attachment on link 0, the frame, and one on link 1, the platform, relative to the
    joint — or to the CoM with attachment_reference="com" —, force_min, force_max), cable set
    `cable_set` (default: the file's default_cable_set). The platform's reference point P is
    CASPR's joint origin. Anything else (more links, other joints or cable types) is an
    InputError naming the element."""
    name, mass, com, inertia = _read_platform(Path(bodies_xml))
    names, anchors, attachments, t_min, t_max = _read_cables(Path(cables_xml), cable_set, com)
    return make_robot(anchors, attachments, mass, com, inertia, t_min, t_max, names, name,
                      where=f"{cables_xml}: ")


@dataclasses.dataclass
class GenericRobot(CableRobotGeometry):
    """A generic robot in a scenario file (`geometry: !GenericRobot {…}`): either the numbers —
    `anchors` a_k and `attachments` b_k (m × 3, m; b_k in the platform frame relative to P),
    `names` (default "1" … "m"), `mass` (kg), `com` (m, platform frame), `inertia` (3 × 3 or 3
    principal moments, kg·m², about the CoM), `t_min`, `t_max` (1 or m values, N) — or CASPR's
    two files `caspr_bodies` and `caspr_cables` (paths relative to the scenario file) with
    `cable_set`. `box` [[x, y, z]_low, [x, y, z]_high] (m) is where the platform's reference
    point may go (default: the anchors' bounding box, down to the floor z = 0 when all anchors
    are above it). The mass, CoM, inertia and limits become
    the scenario's plant and allocator values (`c4drake.scenario.apply_robot`)."""

    anchors: list[list[float]] = dataclasses.field(default_factory=list)
    attachments: list[list[float]] = dataclasses.field(default_factory=list)
    names: Optional[list[str]] = None
    mass: Optional[float] = None
    com: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    inertia: Optional[list[list[float]]] = None
    t_min: list[float] = dataclasses.field(default_factory=lambda: [0.0])
    t_max: list[float] = dataclasses.field(default_factory=lambda: [10_000.0])
    caspr_bodies: Optional[str] = None
    caspr_cables: Optional[str] = None
    cable_set: Optional[str] = None
    box: Optional[list[list[float]]] = None
    name: str = ""

    #: No cube: the platform's inertia is given (`PlantConfig.inertia_moments` never needs it).
    ee_side = None

    def __post_init__(self):
        self._cache_key = None

    def _key(self):
        return repr(dataclasses.astuple(self))

    def robot(self) -> "CableRobot":
        """The `CableRobot` these fields describe (InputError naming the first bad field)."""
        key = self._key()
        if getattr(self, "_cache_key", None) != key:
            self._robot = self._make_robot()
            self._cache_key = key
        return self._robot

    def _make_robot(self) -> CableRobot:
        files = (self.caspr_bodies, self.caspr_cables)
        if any(f is not None for f in files):
            if None in files:
                raise InputError("geometry.caspr_bodies/caspr_cables: give both CASPR files "
                                 "(bodies and cables) or neither")
            defaults = GenericRobot()
            given = [name for name in ("anchors", "attachments", "names", "mass", "com",
                                       "inertia", "t_min", "t_max")
                     if getattr(self, name) != getattr(defaults, name)]
            if given:
                raise InputError(f"geometry.{given[0]}: the CASPR files give the robot; leave "
                                 f"{', '.join(given)} out")
            robot = from_caspr(*files, self.cable_set)
            return dataclasses.replace(robot, name=self.name or robot.name)
        if self.cable_set is not None:
            raise InputError(f"geometry.cable_set = {self.cable_set!r}: only with the CASPR "
                             "files (caspr_bodies, caspr_cables)")
        if self.mass is None or self.inertia is None:
            missing = "mass" if self.mass is None else "inertia"
            raise InputError(f"geometry.{missing}: a generic robot needs anchors, attachments, "
                             "mass and inertia (or the CASPR files caspr_bodies, caspr_cables)")
        return make_robot(self.anchors, self.attachments, self.mass, self.com,
                          self.inertia, self.t_min, self.t_max, self.names, self.name,
                          where="geometry.")

    def validate(self) -> None:
        """InputError naming the first field that is out of range."""
        robot = self.robot()
        self.workspace_box(robot)

    def workspace_box(self, robot=None) -> np.ndarray:
        """(2, 3): the lowest and highest corner where the reference point P may go."""
        if self.box is None:
            anchors = (robot or self.robot()).geometry.anchor_points()
            low, high = anchors.min(axis=0), anchors.max(axis=0)
            low[2] = min(low[2], 0.0)
            return np.stack([low, high])
        try:
            box = np.array(self.box, dtype=float)
        except (TypeError, ValueError):
            box = np.empty(0)
        if box.shape != (2, 3) or not np.all(np.isfinite(box)) or np.any(box[0] >= box[1]):
            raise InputError(f"geometry.box = {self.box!r}: must be [[x, y, z] low, [x, y, z] "
                             "high], finite, low < high (m)")
        return box

    @property
    def cable_names(self) -> tuple[str, ...]:
        return self.robot().geometry.cable_names

    def anchor_points(self) -> np.ndarray:
        return self.robot().geometry.anchor_points()

    def body_points(self) -> np.ndarray:
        return self.robot().geometry.body_points()
