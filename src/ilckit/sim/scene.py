"""Objects around the robot: tables, boxes, fixtures and tools, added in code.

Collision groups keep the physics lean: robot links collide with world objects
but not with each other; tools (shapes on the end-effector) collide with world
objects only.
"""

from __future__ import annotations

import dataclasses

ROBOT, WORLD, TOOL = 1, 2, 4


@dataclasses.dataclass(frozen=True)
class Shape:
    """A primitive shape in the world or on the end-effector.

    Attributes:
        name: Unique geom name.
        kind: ``box`` (size = half extents, 3 values), ``cylinder`` (radius, half
            length) or ``sphere`` (radius,).
        size: Shape size [m], MuJoCo convention as above.
        pos: Position [m] in the world, or in the end-effector frame for a tool.
        euler: Orientation as x-y-z Euler angles [rad].
        friction: Sliding, torsional and rolling friction coefficients.
        rgba: Colour.
        on_tool: True to attach the shape to the end-effector.
        mass: Mass of a tool shape [kg] (world shapes are fixed).
    """

    name: str
    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction: tuple[float, float, float] = (0.5, 0.005, 0.0001)
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.65, 1.0)
    on_tool: bool = False
    mass: float = 0.0


@dataclasses.dataclass
class Scene:
    """The robot's surroundings.

    Attributes:
        shapes: Primitive shapes in the world and on the tool.
        extra_xml: Raw MJCF ``<worldbody>`` children (for fixtures with joints).
        contact_solref: MuJoCo contact (timeconst [s], damping ratio) of world geoms.
        floor: Add a ground plane at z = 0.
        native_ccd: Use MuJoCo's native convex collider; False selects libccd (MuJoCo 4.0's
            native one can return a wrong-side normal for a tilted cylinder rim on a box face).
    """

    shapes: list[Shape] = dataclasses.field(default_factory=list)
    extra_xml: list[str] = dataclasses.field(default_factory=list)
    contact_solref: tuple[float, float] = (0.002, 1.0)
    floor: bool = False
    native_ccd: bool = True

    def add(self, shape: Shape) -> Scene:
        """Add a shape and return the scene (for chaining)."""
        if any(s.name == shape.name for s in self.shapes):
            raise ValueError(f"scene: a shape named '{shape.name}' already exists")
        self.shapes.append(shape)
        return self

    def add_box(self, name: str, half_size: tuple[float, float, float], pos: tuple[float, float, float], **kw) -> Scene:  # type: ignore[no-untyped-def]
        """Add a fixed box (half extents [m]) at ``pos`` [m]."""
        return self.add(Shape(name, "box", tuple(half_size), tuple(pos), **kw))

    def add_table(
        self, top_height: float = 0.0, half_size: tuple[float, float] = (0.6, 0.6), center=(0.5, 0.0)
    ) -> Scene:  # type: ignore[no-untyped-def]
        """Add a 4 cm thick table top whose upper face is at ``top_height`` [m]."""
        half = (half_size[0], half_size[1], 0.02)
        return self.add_box("table", half, (center[0], center[1], top_height - 0.02), rgba=(0.55, 0.4, 0.3, 1.0))

    def add_tool(self, shape: Shape) -> Scene:
        """Attach a shape to the end-effector (its ``pos`` is in the end-effector frame)."""
        return self.add(dataclasses.replace(shape, on_tool=True))

    @property
    def tool_mass(self) -> float:
        """Total mass of the tool shapes [kg] (the plant carries it; the model does not)."""
        return sum(s.mass for s in self.shapes if s.on_tool)
