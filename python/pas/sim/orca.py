"""ORCA crowd simulation with an RVO2-like API (a drop-in for Python-RVO2's ``PyRVOSimulator``).

The solver is the C++ ``pas._core`` implementation of RVO2 2.0 semantics. With
``precision="float32"`` (the default) it reproduces RVO2's float32 trajectories bit for bit;
``precision="float64"`` computes in double.

Units: positions in m, velocities in m/s, times in s. Agents and obstacle vertices are addressed
by the consecutive integer ids that ``add_agent`` and ``add_obstacle`` return.

Switching from Python-RVO2::

    import pas.sim.orca as rvo2                  # instead of: import rvo2
    sim = rvo2.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.0)   # was rvo2.PyRVOSimulator(...)
    a = sim.addAgent((0.0, 0.0))
    sim.setAgentPrefVelocity(a, (1.0, 0.0))
    sim.doStep()
    print(sim.getAgentPosition(a))

Unlike RVO2, every input is checked: a non-positive time step or horizon, a negative distance,
radius or speed, or a NaN/inf anywhere raises ``ValueError`` naming the parameter; a bad agent id
raises ``IndexError``. Coincident agents and duplicate obstacle vertices stay finite.
"""

from __future__ import annotations

import operator
from typing import Optional, Sequence, Tuple

import numpy as np

from pas import _core

__all__ = ["Simulator"]

Vec2 = Tuple[float, float]

_BACKENDS = {"float32": _core.OrcaSimulatorF32, "float64": _core.OrcaSimulatorF64}


def _vec2(value, name: str) -> Vec2:
    """Returns ``value`` as an (x, y) tuple of floats; ValueError when it has not 2 elements."""
    try:
        items = list(value)
    except TypeError:
        raise TypeError(
            f"{name} should be a sequence of 2 numbers, got {type(value).__name__}") from None
    if len(items) != 2:
        raise ValueError(f"{name} should have 2 elements, got {len(items)}")
    try:
        return float(items[0]), float(items[1])
    except (TypeError, ValueError):
        raise TypeError(f"{name} should hold 2 numbers, got {value!r}") from None


class Simulator:
    """An ORCA crowd simulator (RVO2 semantics).

    Args:
        time_step: simulation step, s, > 0.
        neighbor_dist: default centre distance within which other agents are considered, m, >= 0.
        max_neighbors: default number of nearest agents considered, >= 0.
        time_horizon: default horizon of agent-agent avoidance, s, > 0.
        time_horizon_obst: default horizon of agent-obstacle avoidance, s, > 0.
        radius: default agent radius, m, >= 0.
        max_speed: default largest speed, m/s, >= 0.
        velocity: default initial velocity of new agents, m/s.
        precision: ``"float32"`` (RVO2-exact) or ``"float64"``.
    """

    def __init__(
        self,
        time_step: float,
        neighbor_dist: float,
        max_neighbors: int,
        time_horizon: float,
        time_horizon_obst: float,
        radius: float,
        max_speed: float,
        velocity: Sequence[float] = (0.0, 0.0),
        precision: str = "float32",
    ) -> None:
        if precision not in _BACKENDS:
            raise ValueError(f"precision should be 'float32' or 'float64', got {precision!r}")
        self._precision = precision
        self._sim = _BACKENDS[precision](
            time_step, neighbor_dist, operator.index(max_neighbors), time_horizon,
            time_horizon_obst, radius, max_speed)
        self._defaults = dict(
            neighbor_dist=float(neighbor_dist), max_neighbors=operator.index(max_neighbors),
            time_horizon=float(time_horizon), time_horizon_obst=float(time_horizon_obst),
            radius=float(radius), max_speed=float(max_speed))
        self._default_velocity = _vec2(velocity, "velocity")
        if not np.all(np.isfinite(self._default_velocity)):
            raise ValueError(f"velocity must be finite, got {self._default_velocity}")

    # ---- building the scene ------------------------------------------------------------------

    def add_agent(
        self,
        position: Sequence[float],
        neighbor_dist: Optional[float] = None,
        max_neighbors: Optional[int] = None,
        time_horizon: Optional[float] = None,
        time_horizon_obst: Optional[float] = None,
        radius: Optional[float] = None,
        max_speed: Optional[float] = None,
        velocity: Optional[Sequence[float]] = None,
    ) -> int:
        """Adds an agent at ``position`` (m); returns its id. A parameter left None takes the
        simulator default (units and ranges as in the constructor)."""
        d = self._defaults
        return self._sim.add_agent(
            _vec2(position, "position"),
            d["neighbor_dist"] if neighbor_dist is None else neighbor_dist,
            d["max_neighbors"] if max_neighbors is None else operator.index(max_neighbors),
            d["time_horizon"] if time_horizon is None else time_horizon,
            d["time_horizon_obst"] if time_horizon_obst is None else time_horizon_obst,
            d["radius"] if radius is None else radius,
            d["max_speed"] if max_speed is None else max_speed,
            self._default_velocity if velocity is None else _vec2(velocity, "velocity"),
        )

    def add_obstacle(self, vertices: Sequence[Sequence[float]]) -> int:
        """Adds a polygon obstacle, vertices (m) counter-clockwise (>= 2, consecutive duplicates
        dropped); returns the id of its first vertex. Call ``process_obstacles`` afterwards."""
        return self._sim.add_obstacle([_vec2(v, f"vertices[{k}]") for k, v in enumerate(vertices)])

    def process_obstacles(self) -> None:
        """Builds the obstacle tree; obstacles take effect from the next step, none can be added."""
        self._sim.process_obstacles()

    def clear_agents(self) -> None:
        """Removes all agents (obstacles stay); ids restart at 0."""
        self._sim.clear_agents()

    # ---- stepping ----------------------------------------------------------------------------

    def do_step(self) -> None:
        """Advances all agents by one time step."""
        self._sim.do_step()

    def set_time_step(self, time_step: float) -> None:
        """Sets the time step, s, > 0."""
        self._sim.set_time_step(time_step)

    # ---- per-agent state ---------------------------------------------------------------------

    def _agent(self, agent: int) -> int:
        agent = operator.index(agent)
        if agent < 0:
            raise IndexError(f"agent index {agent} out of range, num_agents is {self.num_agents}")
        return agent

    def set_agent_pref_velocity(self, agent: int, velocity: Sequence[float]) -> None:
        """Sets the preferred velocity of an agent, m/s."""
        self._sim.set_agent_pref_velocity(self._agent(agent), _vec2(velocity, "pref_velocity"))

    def set_agent_position(self, agent: int, position: Sequence[float]) -> None:
        """Sets the position of an agent, m."""
        self._sim.set_agent_position(self._agent(agent), _vec2(position, "position"))

    def set_agent_velocity(self, agent: int, velocity: Sequence[float]) -> None:
        """Sets the current velocity of an agent, m/s."""
        self._sim.set_agent_velocity(self._agent(agent), _vec2(velocity, "velocity"))

    def set_agent_max_speed(self, agent: int, max_speed: float) -> None:
        """Sets the largest speed of an agent, m/s, >= 0."""
        self._sim.set_agent_max_speed(self._agent(agent), max_speed)

    def set_agent_radius(self, agent: int, radius: float) -> None:
        """Sets the radius of an agent, m, >= 0."""
        self._sim.set_agent_radius(self._agent(agent), radius)

    def agent_position(self, agent: int) -> Vec2:
        """Position of an agent, m."""
        return self._sim.agent_position(self._agent(agent))

    def agent_velocity(self, agent: int) -> Vec2:
        """Velocity of an agent after the last step, m/s."""
        return self._sim.agent_velocity(self._agent(agent))

    def agent_pref_velocity(self, agent: int) -> Vec2:
        """Preferred velocity of an agent, m/s."""
        return self._sim.agent_pref_velocity(self._agent(agent))

    def agent_radius(self, agent: int) -> float:
        """Radius of an agent, m."""
        return self._sim.agent_radius(self._agent(agent))

    def agent_max_speed(self, agent: int) -> float:
        """Largest speed of an agent, m/s."""
        return self._sim.agent_max_speed(self._agent(agent))

    def agent_neighbors(self, agent: int) -> list:
        """Ids of the agents the last step considered, nearest first."""
        return self._sim.agent_neighbors(self._agent(agent))

    def agent_obstacle_neighbors(self, agent: int) -> list:
        """Obstacle edges (ids of their first vertices) the last step considered, nearest first."""
        return self._sim.agent_obstacle_neighbors(self._agent(agent))

    def agent_orca_lines(self, agent: int) -> np.ndarray:
        """ORCA lines of the last step, shape (L, 4): point (m/s) and unit direction per row."""
        return self._sim.agent_orca_lines(self._agent(agent))

    # ---- whole crowd -------------------------------------------------------------------------

    @property
    def num_agents(self) -> int:
        """Number of agents."""
        return self._sim.num_agents

    def get_num_agents(self) -> int:
        """Number of agents (RVO2's getNumAgents)."""
        return self._sim.num_agents

    @property
    def num_obstacle_vertices(self) -> int:
        """Number of obstacle vertices, including those the obstacle tree split off."""
        return self._sim.num_obstacle_vertices

    @property
    def time_step(self) -> float:
        """Time step, s."""
        return self._sim.time_step

    @property
    def precision(self) -> str:
        """``"float32"`` or ``"float64"``."""
        return self._precision

    def positions(self) -> np.ndarray:
        """Positions of all agents, shape (num_agents, 2), m, in the simulator's dtype (a copy)."""
        return self._sim.positions()

    def velocities(self) -> np.ndarray:
        """Velocities of all agents, shape (num_agents, 2), m/s, in the simulator's dtype."""
        return self._sim.velocities()

    def set_pref_velocities(self, pref_velocities) -> None:
        """Sets every agent's preferred velocity from an array of shape (num_agents, 2), m/s
        (converted to the simulator's dtype). ValueError on a wrong shape or a non-finite value;
        nothing is set then."""
        self._sim.set_pref_velocities(pref_velocities)

    # ---- Python-RVO2 names -------------------------------------------------------------------

    def addAgent(self, pos, neighborDist=None, maxNeighbors=None, timeHorizon=None,
                 timeHorizonObst=None, radius=None, maxSpeed=None, velocity=None) -> int:
        """RVO2 name of :meth:`add_agent`."""
        return self.add_agent(pos, neighborDist, maxNeighbors, timeHorizon, timeHorizonObst,
                              radius, maxSpeed, velocity)

    def addObstacle(self, vertices) -> int:
        """RVO2 name of :meth:`add_obstacle`."""
        return self.add_obstacle(vertices)

    def processObstacles(self) -> None:
        """RVO2 name of :meth:`process_obstacles`."""
        self.process_obstacles()

    def doStep(self) -> None:
        """RVO2 name of :meth:`do_step`."""
        self.do_step()

    def getNumAgents(self) -> int:
        """RVO2 name of :attr:`num_agents`."""
        return self.num_agents

    def getAgentPosition(self, agent_no: int) -> Vec2:
        """RVO2 name of :meth:`agent_position`."""
        return self.agent_position(agent_no)

    def getAgentVelocity(self, agent_no: int) -> Vec2:
        """RVO2 name of :meth:`agent_velocity`."""
        return self.agent_velocity(agent_no)

    def getAgentPrefVelocity(self, agent_no: int) -> Vec2:
        """RVO2 name of :meth:`agent_pref_velocity`."""
        return self.agent_pref_velocity(agent_no)

    def getAgentRadius(self, agent_no: int) -> float:
        """RVO2 name of :meth:`agent_radius`."""
        return self.agent_radius(agent_no)

    def getAgentMaxSpeed(self, agent_no: int) -> float:
        """RVO2 name of :meth:`agent_max_speed`."""
        return self.agent_max_speed(agent_no)

    def setAgentPrefVelocity(self, agent_no: int, velocity) -> None:
        """RVO2 name of :meth:`set_agent_pref_velocity`."""
        self.set_agent_pref_velocity(agent_no, velocity)

    def setAgentPosition(self, agent_no: int, position) -> None:
        """RVO2 name of :meth:`set_agent_position`."""
        self.set_agent_position(agent_no, position)

    def setAgentVelocity(self, agent_no: int, velocity) -> None:
        """RVO2 name of :meth:`set_agent_velocity`."""
        self.set_agent_velocity(agent_no, velocity)

    def setAgentMaxSpeed(self, agent_no: int, max_speed: float) -> None:
        """RVO2 name of :meth:`set_agent_max_speed`."""
        self.set_agent_max_speed(agent_no, max_speed)

    def setAgentRadius(self, agent_no: int, radius: float) -> None:
        """RVO2 name of :meth:`set_agent_radius`."""
        self.set_agent_radius(agent_no, radius)

    def setTimeStep(self, time_step: float) -> None:
        """RVO2 name of :meth:`set_time_step`."""
        self.set_time_step(time_step)

    def getTimeStep(self) -> float:
        """RVO2 name of :attr:`time_step`."""
        return self.time_step

    def getNumObstacleVertices(self) -> int:
        """RVO2 name of :attr:`num_obstacle_vertices`."""
        return self.num_obstacle_vertices

    def __repr__(self) -> str:
        return (f"pas.sim.orca.Simulator(num_agents={self.num_agents}, time_step={self.time_step}, "
                f"precision={self._precision!r})")
