"""A per-process pybullet connection that is emptied (or its bodies reset) for every throw.

Connecting a DIRECT client costs 4-30 ms on a loaded machine, about as much
as the rest of a whole throw, and a learning run makes thousands of throws. So each
process keeps one connection, and every throw starts by emptying it and
setting *every* engine parameter the throw depends on, exactly as
:class:`kinpractice.sim.world.World` does for a new connection (the world's
parameters stay set while it is only emptied; they are set again after a full
reset). A throw may instead leave its bodies for the next throw of the same
kind (``reuse_key`` of :func:`fresh_client`; building a body costs ~0.5 ms),
which resets their state; those throws are bit-identical too (tested). Emptying is
removing every body and user constraint; the collision shapes are kept and
reused (:meth:`BoundClient.cached_shape`), because ``resetSimulation`` --
which rebuilds the whole dynamics world -- costs about 1 ms, as much as 25
physics steps of a throw. A throw that made pictures (visual shapes, which
pybullet cannot remove, and whatever its ``setup`` added) makes the next
throw start with a full ``resetSimulation``, and so does every
:data:`FULL_RESET_EVERY`-th throw (pybullet holds a little memory per removed
body until a reset). Either way the result is a fresh world: the throws are
bit-identical to throws in a brand-new connection (the tests compare throws
after removals and after a full reset with the same throw in a new
connection; the broadphase pairs are sorted, ``deterministicOverlappingPairs``,
so no leftover of an earlier throw orders the contacts). Nothing of it is pickled: the task object holds plain
configuration only.
"""

from __future__ import annotations

import functools
import os

_CONNECTION: dict[int, "BoundClient"] = {}
_GUI_CONNECTION: dict[int, "BoundClient"] = {}
_PYBULLET: list = []
#: Throws between two full ``resetSimulation`` calls of the reused connection.
FULL_RESET_EVERY = 200


class BoundClient:
    """pybullet's functions bound to one physics client id (cached per attribute).

    ``pybullet_utils.bullet_client.BulletClient`` builds a new ``functools.partial``
    on every attribute access; a throw makes ~10 calls per step, so the bound
    functions are cached here instead.
    """

    def __init__(self, client_id: int):
        import pybullet

        self._pb = pybullet
        self.client_id = client_id
        self._shapes: dict = {}
        #: The PhysicsSettings last applied; emptying keeps them, a full reset forgets them.
        self.settings = None
        self.needs_full_reset = False
        self._emptied = 0
        #: Bodies the last throw left for the next one with the same ``kept_key`` (see :func:`fresh_client`).
        self.kept = None
        self.kept_key = None

    def cached_shape(self, key, create) -> int:
        """The collision shape made by ``create()`` for ``key``, made once per emptied world."""
        shape = self._shapes.get(key)
        if shape is None:
            shape = self._shapes[key] = create()
        return shape

    def empty(self, full_reset: bool = False) -> None:
        """Remove every body and user constraint; ``resetSimulation`` instead if asked or needed."""
        pb, cid = self._pb, self.client_id
        self.kept = self.kept_key = None
        # pybullet keeps ~8 kB per removed body until the world is reset: a full reset
        # every FULL_RESET_EVERY throws bounds that (measured: flat memory over 4000 worlds).
        if full_reset or self.needs_full_reset or self._emptied >= FULL_RESET_EVERY:
            pb.resetSimulation(physicsClientId=cid)
            self._shapes.clear()
            self.settings = None
            self._emptied = 0
        else:
            self._emptied += 1
            for k in range(pb.getNumConstraints(physicsClientId=cid) - 1, -1, -1):
                pb.removeConstraint(pb.getConstraintUniqueId(k, physicsClientId=cid), physicsClientId=cid)
            for k in range(pb.getNumBodies(physicsClientId=cid) - 1, -1, -1):
                pb.removeBody(pb.getBodyUniqueId(k, physicsClientId=cid), physicsClientId=cid)
        self.needs_full_reset = bool(full_reset)

    def __getattr__(self, name):
        attr = getattr(self._pb, name)
        if callable(attr) and not isinstance(attr, type):
            attr = functools.partial(attr, physicsClientId=self.client_id)
        self.__dict__[name] = attr
        return attr


def pybullet_module():
    """The pybullet module, imported once without its banner.

    :func:`kinpractice.sim._silence.import_pybullet` redirects and flushes the
    standard streams on every call (0.1-0.2 ms); a throw needs the module a few times.
    """
    if not _PYBULLET:
        from kinpractice.sim._silence import import_pybullet

        _PYBULLET.append(import_pybullet())
    return _PYBULLET[0]


def fresh_client(timestep_s: float, solver_iterations: int, gravity_m_s2=(0.0, 0.0, -9.81),
                 contact_breaking_threshold_m: float = 0.002, for_pictures: bool = False,
                 reuse_key=None, gui: bool = False) -> BoundClient:
    """This process's DIRECT client, emptied and with all engine parameters set (no bodies).

    The parameters are those of :class:`kinpractice.sim.world.PhysicsSettings`
    (fixed step, solver iterations, no sub-steps, deterministic overlapping pairs).
    ``for_pictures``: the throw will add visual shapes or other bodies, so the
    world is fully reset now and again before the next throw.

    ``reuse_key``: if the last throw kept its bodies (``client.kept``) under this
    same key, the world is not emptied and ``client.kept`` is left for the
    caller to reset; otherwise the world is emptied and ``client.kept`` is None.
    
    ``gui``: the process's GUI connection (:func:`kinpractice.sim.world.gui_client`)
    instead of the DIRECT one, fully reset, for watching the throw; it keeps nothing.
    """
    from kinpractice.sim._silence import c_stdout_silenced
    from kinpractice.sim.world import PhysicsSettings, apply_settings

    pybullet = pybullet_module()
    if gui:
        return _gui_client(pybullet, timestep_s, solver_iterations, gravity_m_s2, contact_breaking_threshold_m)

    pid = os.getpid()
    c = _CONNECTION.get(pid)
    if c is not None and not pybullet.getConnectionInfo(physicsClientId=c.client_id)["isConnected"]:
        c = None
    if c is None:
        with c_stdout_silenced():
            c = BoundClient(pybullet.connect(pybullet.DIRECT))
        _CONNECTION.clear()
        _CONNECTION[pid] = c
    reuse = (reuse_key is not None and not for_pictures and not c.needs_full_reset and c.kept is not None
             and c.kept_key == reuse_key)
    if not reuse:
        c.empty(full_reset=for_pictures)
    settings = PhysicsSettings(
        timestep_s=float(timestep_s),
        solver_iterations=int(solver_iterations),
        gravity_m_s2=tuple(float(v) for v in gravity_m_s2),
        contact_breaking_threshold_m=float(contact_breaking_threshold_m),
    )
    # Removing bodies leaves the world's engine parameters as they were set; only a
    # new connection, a full reset or different settings need them set (again). The
    # contact breaking threshold is the exception: Bullet keeps it in one global
    # variable that any other world of the process may have set, so it is set every time.
    if settings != c.settings:
        apply_settings(c.client_id, settings)
        c.settings = settings
    else:
        pybullet.setPhysicsEngineParameter(contactBreakingThreshold=settings.contact_breaking_threshold_m,
                                           physicsClientId=c.client_id)
    return c


def _gui_client(pybullet, timestep_s, solver_iterations, gravity_m_s2, contact_breaking_threshold_m) -> BoundClient:
    from kinpractice.sim.world import PhysicsSettings, apply_settings, gui_client

    client_id = gui_client()._client
    c = _GUI_CONNECTION.get(client_id)
    if c is None:
        _GUI_CONNECTION.clear()
        c = _GUI_CONNECTION[client_id] = BoundClient(client_id)
    c.empty(full_reset=True)
    c.needs_full_reset = True
    pybullet.configureDebugVisualizer(pybullet.COV_ENABLE_RENDERING, 1, physicsClientId=client_id)
    apply_settings(client_id, PhysicsSettings(
        timestep_s=float(timestep_s),
        solver_iterations=int(solver_iterations),
        gravity_m_s2=tuple(float(v) for v in gravity_m_s2),
        contact_breaking_threshold_m=float(contact_breaking_threshold_m),
    ))
    return c


def close_client() -> None:
    """Disconnect this process's client (tests use it to compare with a brand-new connection)."""
    c = _CONNECTION.pop(os.getpid(), None)
    if c is not None:
        try:
            c._pb.disconnect(physicsClientId=c.client_id)
        except c._pb.error:  # already gone
            pass
