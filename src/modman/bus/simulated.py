"""A simulated ModMan bus: physical modules with their slaves, connectors, and MuJoCo physics.

The bus owns the physical world: which module is mated to which port at which offset, each
module's joint angles, and the physics (:class:`~modman.sim.simulated.SimulatedHardware`) of the
robot the connected modules form. Plugging or unplugging a connector (:meth:`SimulatedBus.attach`,
:meth:`SimulatedBus.detach`) rebuilds the physics at once, carrying the joint state (links, rotors,
velocities) of the modules that stay; unplugged modules keep their joint angles and bring them back
when plugged in again. The master finds out on its next cycle, as a real one would: the topology
:attr:`~SimulatedBus.generation` changed.

Faults for tests and demos: :meth:`SimulatedBus.fail` silences a slave (it and everything behind
it stop answering, as on an EtherCAT line, and their brakes engage; the master finds out from the
missing answers, not from the generation); :meth:`SimulatedBus.recover` makes it answer again, and
when that brings back slaves the last scan did not see (the master rescanned while they were
silent) it is a topology change: the generation increments, so the master rescans and models them.
:meth:`SimulatedBus.corrupt` makes a slave report a given code string.

Plugging is all or nothing: :meth:`~SimulatedBus.attach` and :meth:`~SimulatedBus.detach` check
everything first and raise :class:`~modman.bus.errors.BusError` with the bus (matings, generation,
physics) as it was.

Grippers (module ``004``): the gripper's slave reports its code like any module and takes a
:class:`~modman.control.gripper.GripperCommand` (:meth:`SimulatedBus.gripper_command`), reporting
a :class:`~modman.control.gripper.GripperState` (:meth:`SimulatedBus.gripper_state`); its
force controller runs on the slave, once per cycle. A rebuild keeps each gripper's opening but
not its command (a grip is commanded again after a topology change); its jaws are no joints of
the process image.

Slave-side safety: a slave that is disabled, unreachable, or gets no command in a cycle engages its
brake and drives no current; a newly plugged module starts braked until the master enables it.
Joints off every branch in use are locked at zero (as the model draws them).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import validate
from modman.assembly import Assembly, Instance, assemble
from modman.bus.errors import BusError
from modman.bus.interface import BusInputs
from modman.bus.slave import OFFSET_DEGREES, Slave
from modman.bus.topology import SlaveReport
from modman.catalog import Catalog, as_catalog
from modman.control.gripper import GripperCommand, GripperState
from modman.errors import ConfigurationError, ModmanError, UnknownNameError, one_of
from modman.model import Model, build_model
from modman.sim.gripper import SimulatedGripper
from modman.sim.physics import JointState, return_freed_memory
from modman.sim.simulated import SimConfig, SimulatedHardware
from modman.typing import Array

__all__ = ["Mating", "SimulatedBus"]

Key = tuple[str, int]  # (serial, module joint)


@dataclass(frozen=True, slots=True)
class Mating:
    """A mated connector: the child module's port on its parent's port."""

    parent: str
    parent_port: int
    port: int
    offset_deg: int


class SimulatedBus:
    """The simulated modules, their connections and the physics of the robot they form.

    Build one with :meth:`from_codes` (or from a base alone, then :meth:`plug` modules).

    Args:
        base: Module ID of the base (the module fixed to the world).
        catalog: The modules that physically exist (built-in catalog by default).
        config: Simulation options.
        seed: Seed of the encoder noise (a non-negative integer).
        base_serial: Serial of the base's slave.

    Raises:
        BusError: ``base`` is not a base module, or ``base_serial`` is not a non-empty string.
        UnknownModuleError: ``base`` is not in the catalog.
        ConfigurationError: ``seed`` is not ``None`` or a non-negative integer.
    """

    def __init__(
        self,
        base: str = "000",
        *,
        catalog: Catalog | None = None,
        config: SimConfig | None = None,
        seed: int | None = None,
        base_serial: str = "S0",
    ) -> None:
        catalog = as_catalog(catalog)
        if seed is not None:
            seed = validate.integer(seed, "seed", low=0)
        _check_serial(base_serial, "base_serial")
        self.catalog = catalog
        spec = self.catalog[base]
        if spec.kind != "base":
            raise BusError(f"module {base} ({spec.name}) is not a base")
        self.config = config or SimConfig()
        self._rng = np.random.default_rng(seed)
        self._base = base_serial
        self._slaves: dict[str, Slave] = {base_serial: Slave(base_serial, spec)}
        self._mating: dict[str, Mating] = {}
        self._angles: dict[Key, float] = {}  # joint angles of modules outside the physics
        self._grip_widths: dict[str, float] = {}  # the last opening of each gripper, per serial
        self._serials_phys: tuple[str, ...] = ()  # serial of each instance of the physics' assembly
        self._failed: set[str] = set()
        self._serial_count = 1
        self._generation = 0
        self._time_offset = 0.0
        self._layout: tuple[str, ...] = ()
        self._offsets: dict[str, int] = {}
        self._image_enc = np.zeros(0)
        self._brakes_applied: NDArray[np.bool_] | None = None
        self._written = False
        self._keys: tuple[Key, ...] = ()
        self._answered = np.zeros(0, dtype=bool)
        self._answered_out = self._answered
        self._io_identity = False
        self._io_joints = self._io_slots = self._io_slave_pos = np.zeros(0, dtype=np.int64)
        self.hardware: SimulatedHardware
        from modman.bus import _kernels  # numba, compiled (or loaded) when a bus is made

        self._k = _kernels
        self._pwm_phys = np.zeros(0)
        self._brakes = np.zeros(0, dtype=bool)
        self._rebuild(initial=True)

    @classmethod
    def from_codes(
        cls,
        codes: str | Assembly,
        *,
        catalog: Catalog | None = None,
        config: SimConfig | None = None,
        seed: int | None = None,
        q0: ArrayLike | None = None,
    ) -> SimulatedBus:
        """The modules of an assembly, plugged together; serials ``S0, S1, ...`` in instance order.

        Args:
            codes: Connection codes or an assembly.
            catalog: Catalog of the codes and of the physical modules.
            config: Simulation options.
            seed: Seed of the encoder noise.
            q0: ``(n,)`` initial joint positions in the assembly's model order (zeros by default).

        Raises:
            ConfigurationError: ``codes`` is neither a string nor an assembly, a bad ``seed`` or
                ``q0``.
            CodeError: Malformed codes.
            AssemblyError: Codes that do not form an assembly.
        """
        if isinstance(codes, str):
            asm = assemble(codes, catalog)
        elif isinstance(codes, Assembly):
            asm = codes
        else:
            raise ConfigurationError(
                f"codes must be a connection code string or an Assembly, got {type(codes).__name__}"
            )
        bus = cls(asm.instances[0].module_id, catalog=asm.catalog, config=config, seed=seed)
        serials = [bus._base]
        for inst in asm.instances[1:]:
            assert inst.parent is not None and inst.parent_port is not None and inst.port is not None
            serial = bus.new_module(inst.module_id)
            bus._mate(
                serial, serials[inst.parent], inst.parent_port, inst.port, OFFSET_DEGREES[inst.offset - 1]
            )
            serials.append(serial)
        if q0 is not None:
            model = build_model(asm)
            q = model.check_q(q0)
            for k, j in enumerate(model.joints):
                bus._angles[(serials[j.instance], j.module_joint)] = float(q[k])
        bus._rebuild(initial=True)
        return bus

    # --- the physical world ----------------------------------------------------------------------

    @property
    def model(self) -> Model:
        """The model of the robot the connected modules physically form (the simulator's truth)."""
        return self.hardware.model

    @property
    def serials(self) -> tuple[str, ...]:
        """Serials of every module, connected or loose."""
        return tuple(self._slaves)

    def slave(self, serial: str) -> Slave:
        """The slave of a module.

        Raises:
            UnknownNameError: No module has that serial.
        """
        if not isinstance(serial, str):  # a list is unhashable: name the problem, not the dict's
            raise UnknownNameError(
                f"a serial is a string, got {type(serial).__name__} {serial!r}, {one_of(self._slaves)}"
            )
        try:
            return self._slaves[serial]
        except KeyError:
            raise UnknownNameError(f"no module with serial {serial!r}, {one_of(self._slaves)}") from None

    def connected(self) -> tuple[str, ...]:
        """Serials of the modules connected to the base, in topology order (the base first)."""
        return tuple(s for s, _ in self._walk())

    def new_module(self, module_id: str, *, serial: str | None = None) -> str:
        """Take a new module out of the box (loose, not connected); returns its serial.

        Raises:
            UnknownModuleError: ``module_id`` is not in the catalog.
            BusError: A base module, or ``serial`` is not a non-empty string or is already used.
        """
        if serial is not None:
            _check_serial(serial, "serial")
        spec = self.catalog[module_id]
        if spec.kind == "base":
            raise BusError(
                f"module {module_id} ({spec.name}) is a base: a bus has one base, fixed to the world"
            )
        if serial is None:
            while f"S{self._serial_count}" in self._slaves:
                self._serial_count += 1
            serial = f"S{self._serial_count}"
        if serial in self._slaves:
            raise BusError(f"serial {serial!r} is already used")
        self._slaves[serial] = Slave(serial, spec)
        return serial

    def attach(self, serial: str, *, parent: str, parent_port: int, port: int = 0, offset: int = 0) -> None:
        """Plug loose module ``serial`` (with whatever hangs from it) into a free port of ``parent``.

        Args:
            serial: The module to plug in (loose: never attached, or detached).
            parent: Serial of the module it is plugged into.
            parent_port: The parent's port.
            port: The module's own port that mates.
            offset: Offset angle in degrees (0, 90, 180, 270).

        Raises:
            UnknownNameError: ``serial`` or ``parent`` is no module of this bus.
            BusError: The module is not loose, the port is taken or is the parent's own parent
                port, the module's own ``port`` is not one it has or is taken by a module hanging
                from it, a bad offset, or the parent is not connected to the base through this
                bus (a loose module). The bus is left as it was.
        """
        self._mate(serial, parent, parent_port, port, offset)
        try:
            self._topology_changed()
        except ModmanError as exc:  # a robot the physics cannot build: unplug it again
            self._unmate(serial)
            raise BusError(f"cannot plug module {serial} into {parent} port {parent_port}: {exc}") from None

    def plug(self, module_id: str, *, parent: str, parent_port: int, port: int = 0, offset: int = 0) -> str:
        """A new module plugged into ``parent``: :meth:`new_module` then :meth:`attach`."""
        serial = self.new_module(module_id)
        try:
            self.attach(serial, parent=parent, parent_port=parent_port, port=port, offset=offset)
        except ModmanError:
            del self._slaves[serial]
            raise
        return serial

    def detach(self, serial: str) -> tuple[str, ...]:
        """Unplug module ``serial`` from its parent; it and its subtree become loose.

        Returns:
            The serials that left the robot (``serial`` first).

        Raises:
            UnknownNameError: No module has that serial.
            BusError: The module is not plugged into anything (or the robot left behind cannot be
                built; the bus is left as it was).
        """
        self.slave(serial)
        if serial not in self._mating:
            raise BusError(f"module {serial} is not plugged into anything")
        before = set(self.connected())
        self._park()
        mating = self._mating.pop(serial)
        slave = self._slaves[serial]
        port, offset = slave.port, slave.offset
        slave.disconnect()
        gone = tuple(s for s in self._subtree(serial) if s in before)
        try:
            self._topology_changed()
        except ModmanError as exc:
            self._mating[serial] = mating
            slave.port, slave.offset = port, offset
            raise BusError(f"cannot unplug module {serial}: {exc}") from None
        return gone

    def fail(self, serial: str) -> None:
        """Silence a slave: it and everything behind it stop answering (their brakes engage).

        Not a topology change (the generation stays): the master notices the missing answers.

        Raises:
            UnknownNameError: No module has that serial.
        """
        self.slave(serial)
        self._failed.add(serial)
        self._refresh_io()

    def recover(self, serial: str) -> None:
        """A failed slave answers again (with everything behind it that is not failed itself).

        Slaves in the process image of the last scan simply answer again. Slaves that come back
        and are not in it (the master rescanned while they were silent, e.g. on ``reset()``) are
        a topology change, as new slaves appearing on an EtherCAT line are: the generation
        increments, so the master rescans and models them (a motion running then is aborted).

        Raises:
            UnknownNameError: No module has that serial.
        """
        self.slave(serial)
        if serial not in self._failed:
            return
        self._failed.discard(serial)
        scanned = set(self._layout)
        if any(s not in scanned for s, _ in self._walk() if not self._unreachable(s)):
            self._generation += 1
        self._refresh_io()

    def corrupt(self, serial: str, code: str | None) -> None:
        """Make a slave report ``code`` for every chain (``None``: report its true codes again).

        Any string is allowed (a slave reporting garbage is what this simulates); the master
        rejects it on its next scan.

        Raises:
            UnknownNameError: No module has that serial.
            BusError: ``code`` is neither a string nor ``None``.
        """
        if code is not None and not isinstance(code, str):
            raise BusError(f"corrupt: code must be a string (what the slave reports) or None, got {code!r}")
        self.slave(serial).forced_code = code

    # --- the Bus protocol -------------------------------------------------------------------------

    @property
    def period(self) -> float:
        """Cycle time (s)."""
        return self.hardware.period

    @property
    def generation(self) -> int:
        """Topology generation (increments on every attach, detach and rescan-worthy recover).

        A :meth:`recover` counts when it brings back slaves the last scan did not see.
        """
        return self._generation

    def time(self) -> float:
        """Bus clock (s), continuous across physics rebuilds."""
        return self._time_offset + self.hardware.time()

    def scan(self) -> tuple[SlaveReport, ...]:
        """The reachable slaves in topology order with their codes; sets the process-image layout.

        A failed slave does not answer the scan, and the slaves behind it cannot be reached.
        """
        walk = [(s, m) for s, m in self._walk() if not self._unreachable(s)]
        position = {s: k for k, (s, _) in enumerate(walk)}
        children: dict[str, list[int]] = {}
        for _, m in walk:
            if m is not None:
                children.setdefault(m.parent, []).append(m.parent_port)
        reports = []
        for s, m in walk:
            slave = self._slaves[s]
            spec = slave.spec
            used = sorted(children.get(s, []))
            if spec.is_terminal:
                ports: list[int | None] = [None]
            elif used:
                ports = list(used)
            else:  # a leaf: a chain ends at each of its free ports
                ports = [p for p in range(len(spec.ports)) if p != slave.port]
            try:
                codes = tuple((p, slave.code(p)) for p in ports)
            except BusError as exc:  # a slave that cannot name its branch reports garbage
                codes = tuple((p, f"?{exc}") for p in ports)
            reports.append(
                SlaveReport(
                    serial=s,
                    parent=None if m is None else position[m.parent],
                    parent_port=None if m is None else m.parent_port,
                    codes=codes,
                    joints=spec.dof,
                )
            )
        self._layout = tuple(s for s, _ in walk)
        offsets = np.cumsum([0] + [self._slaves[s].spec.dof for s in self._layout])
        self._offsets = {s: int(offsets[k]) for k, s in enumerate(self._layout)}
        self._image_enc = np.zeros(int(offsets[-1]))
        self._refresh_io()
        return tuple(reports)

    def read(self) -> BusInputs:
        """Encoder values and answer flags of the current cycle (layout of the last scan)."""
        measured = self.hardware.read_encoders()
        if self._io_identity:
            self._image_enc = measured  # a fresh array: the last values of every slot
        else:
            self._image_enc[self._io_slots] = measured[self._io_joints]
        return BusInputs(self._image_enc.copy(), self._answered_out)

    def write(self, pwm: ArrayLike, enable: ArrayLike) -> None:
        """PWM per image value and enable per slave (layout of the last scan) for this cycle."""
        u = pwm if type(pwm) is np.ndarray and pwm.dtype == np.float64 else np.asarray(pwm, dtype=np.float64)
        en = (
            enable
            if type(enable) is np.ndarray and enable.dtype == np.bool_
            else np.asarray(enable, dtype=bool)
        )
        if u.shape != self._image_enc.shape or en.shape != (len(self._layout),):
            raise ConfigurationError(
                f"bus write needs {len(self._image_enc)} PWM values and {len(self._layout)} enable flags, "
                f"got shapes {u.shape} and {en.shape}"
            )
        applied = self._brakes_applied
        changed = self._k.route_pwm(
            u,
            en,
            self._answered,
            self._io_joints,
            self._io_slots,
            self._io_slave_pos,
            self._pwm_phys,
            self._brakes,
            applied if applied is not None else self._brakes,
        )
        if changed or applied is None:
            self.hardware.set_brakes(self._brakes)
            self._brakes_applied = self._brakes.copy()
        self.hardware.write_pwm(self._pwm_phys)
        self._written = True

    def wait(self) -> None:
        """Advance the physics one cycle; slaves that got no command this cycle brake."""
        if not self._written:
            self._apply(np.zeros(self.hardware.model.dof), np.ones(self.hardware.model.dof, dtype=bool))
        self._written = False
        self.hardware.wait()

    # --- internals -----------------------------------------------------------------------------

    def _apply(self, pwm_phys: Array, brakes: NDArray[np.bool_]) -> None:
        if self._brakes_applied is None or not np.array_equal(brakes, self._brakes_applied):
            self.hardware.set_brakes(brakes)
            self._brakes_applied = brakes.copy()
        self.hardware.write_pwm(pwm_phys)

    def _mate(self, serial: str, parent: str, parent_port: int, port: int, offset: int) -> None:
        """Check a mating completely, then record it (a raise leaves everything as it was)."""
        child, par = self.slave(serial), self.slave(parent)
        if serial in self._mating or serial == self._base:
            raise BusError(f"module {serial} is already plugged in: detach it first")
        if parent in self._subtree(serial):
            raise BusError(f"module {parent} hangs from {serial}: cannot plug {serial} into it")
        if parent not in self.connected():
            raise BusError(
                f"module {parent} is loose (not connected to the base): plug it in before plugging "
                f"{serial} into it"
            )
        spec = par.spec
        where = f"module {parent} ({spec.id} {spec.name})"
        parent_port = validate.integer(parent_port, f"{where}: port", error=BusError)
        if not 0 <= parent_port < len(spec.ports):
            raise BusError(f"{where} has no port {parent_port}, {one_of(range(len(spec.ports)))}")
        if spec.is_terminal:
            raise BusError(f"{where} is an end effector: nothing plugs into it")
        if parent != self._base and parent_port == par.port:
            raise BusError(f"{where}: port {parent_port} is its own connection toward its parent")
        for other, m in self._mating.items():
            if m.parent == parent and m.parent_port == parent_port:
                raise BusError(f"{where}: port {parent_port} is taken by module {other}")
            if m.parent == serial and m.parent_port == port:  # a loose subtree hangs from that port
                raise BusError(
                    f"module {serial} ({child.spec.id} {child.spec.name}): its port {port} is taken by "
                    f"module {other}, it cannot also mate toward {parent}"
                )
        child.connect(port, offset)  # checks the port and the offset before it changes anything
        self._mating[serial] = Mating(parent, parent_port, port, offset)

    def _unmate(self, serial: str) -> None:
        """Undo a :meth:`_mate` (the module was loose before it)."""
        del self._mating[serial]
        self._slaves[serial].disconnect()

    def _subtree(self, serial: str) -> list[str]:
        out = [serial]
        k = 0
        while k < len(out):
            out.extend(c for c, m in self._mating.items() if m.parent == out[k])
            k += 1
        return out

    def _walk(self) -> list[tuple[str, Mating | None]]:
        """Connected modules depth first from the base, child ports ascending (EtherCAT order)."""
        kids: dict[str, list[tuple[int, str]]] = {}
        for c, m in self._mating.items():
            kids.setdefault(m.parent, []).append((m.parent_port, c))
        out: list[tuple[str, Mating | None]] = []

        def visit(s: str) -> None:
            out.append((s, self._mating.get(s)))
            for _, c in sorted(kids.get(s, [])):
                visit(c)

        visit(self._base)
        return out

    def _unreachable(self, serial: str) -> bool:
        s: str | None = serial
        while s is not None:
            if s in self._failed:
                return True
            m = self._mating.get(s)
            s = m.parent if m is not None else None
        return False

    def _physical_assembly(self) -> tuple[Assembly, tuple[str, ...]]:
        walk = self._walk()
        index = {s: k for k, (s, _) in enumerate(walk)}
        instances = []
        end_ports: dict[int, list[int]] = {}
        has_child = {m.parent for _, m in walk if m is not None}
        for k, (s, m) in enumerate(walk):
            slave = self._slaves[s]
            if m is None:
                instances.append(Instance(slave.spec.id))
            else:
                instances.append(
                    Instance(
                        slave.spec.id,
                        parent=index[m.parent],
                        parent_port=m.parent_port,
                        port=m.port,
                        offset=OFFSET_DEGREES.index(m.offset_deg) + 1,
                    )
                )
            if s not in has_child and not slave.spec.is_terminal:
                end_ports[k] = [p for p in range(len(slave.spec.ports)) if p != slave.port]
        asm = Assembly.from_instances(instances, self.catalog, end_ports=end_ports)
        return asm, tuple(s for s, _ in walk)

    def _park(self) -> None:
        """Remember the joint angles of the current physics, per (serial, module joint)."""
        hw = getattr(self, "hardware", None)
        if hw is None:
            return
        q = hw.q_true
        for k, key in enumerate(self._keys):
            self._angles[key] = float(q[k])

    def _topology_changed(self) -> None:
        self._rebuild(initial=False)
        self._generation += 1  # only once the new physics stands: a failed rebuild changed nothing

    def _rebuild(self, *, initial: bool) -> None:
        """New physics for the connected modules; nothing changes until it is built."""
        old: SimulatedHardware | None = None if initial else self.hardware
        old_state = old.state() if old is not None else None
        if old is not None:  # the grippers' openings, per serial (they survive a rebuild or unplugging)
            for grip in old.grippers:
                self._grip_widths[self._serials_phys[grip.info.instance]] = grip.true_width_m
        old_index = {key: k for k, key in enumerate(self._keys)} if old is not None else {}
        asm, serials = self._physical_assembly()
        model = build_model(asm)
        keys = tuple((serials[j.instance], j.module_joint) for j in model.joints)
        # a joint pushed into its (soft) limit may sit past it; the state of the modules that stay is
        # restored exactly below, so the starting angles need only be valid
        q0 = np.clip([self._angles.get(key, 0.0) for key in keys], model.lower, model.upper)
        rng_state = self._rng.bit_generator.state
        encoder_seed = int(self._rng.integers(2**63))
        try:
            hw = SimulatedHardware(model, config=self.config, q0=q0, seed=encoder_seed)
        except BaseException:
            self._rng.bit_generator.state = rng_state
            raise
        if old is not None:
            self._time_offset += old.time()
        if old_state is not None:
            # the modules that stay keep their full state: links, rotors and velocities
            st = hw.state()
            fields = (st.q.copy(), st.qd.copy(), st.rotor_q.copy(), st.rotor_qd.copy())
            olds = (old_state.q, old_state.qd, old_state.rotor_q, old_state.rotor_qd)
            for k, key in enumerate(keys):
                if key in old_index:
                    for new, prev in zip(fields, olds, strict=True):
                        new[k] = prev[old_index[key]]
            hw.reset(q0, state=JointState(*fields))
        for grip in hw.grippers:
            width = self._grip_widths.get(serials[grip.info.instance])
            if width is not None:
                closed, full = grip.spec.width_range
                grip.reset(width_m=min(max(width, closed), full))
        self.hardware = hw
        self._pwm_phys = np.zeros(model.dof)
        self._brakes = np.ones(model.dof, dtype=bool)
        self._keys = keys
        self._serials_phys = serials
        self._brakes_applied = None
        self._refresh_io()
        self._apply(np.zeros(model.dof), np.ones(model.dof, dtype=bool))  # start braked
        del old, old_state  # the previous MuJoCo model and data are freed here ...
        return_freed_memory()  # ... and their pages handed back (see return_freed_memory)

    def _refresh_io(self) -> None:
        """Index arrays between physics joints and the process image of the last scan."""
        keys = self._keys
        layout_pos = {s: k for k, s in enumerate(self._layout)}
        self._answered = np.array([not self._unreachable(s) for s in self._layout], dtype=bool)
        joints, slots, slave_pos = [], [], []
        for k, (serial, mj) in enumerate(keys):
            if serial in self._offsets and not self._unreachable(serial):
                joints.append(k)
                slots.append(self._offsets[serial] + mj)
                slave_pos.append(layout_pos[serial])
        self._io_joints = np.array(joints, dtype=np.int64)
        self._io_slots = np.array(slots, dtype=np.int64)
        self._io_slave_pos = np.array(slave_pos, dtype=np.int64)
        # every physics joint answers in its own image slot (the usual case): a reading is the image
        n = len(keys)
        self._io_identity = len(joints) == n == len(self._image_enc) and joints == slots == list(range(n))
        # handed out with every read: read-only, replaced (not written) when it changes
        self._answered_out = self._answered.copy()
        self._answered_out.setflags(write=False)

    # --- grippers: a command and a state per gripper slave ---------------------------------------

    def _gripper(self, serial: str) -> SimulatedGripper:
        """The simulated gripper of slave ``serial``; it must be connected and answering."""
        slave = self.slave(serial)
        if slave.spec.gripper is None:
            raise BusError(f"slave {serial} ({slave.spec.id} {slave.spec.name}) has no gripper")
        if serial not in self._serials_phys or self._unreachable(serial):
            raise BusError(f"gripper slave {serial} does not answer (not connected or behind a failed slave)")
        instance = self._serials_phys.index(serial)
        return next(g for g in self.hardware.grippers if g.info.instance == instance)

    def gripper_command(self, serial: str, command: GripperCommand) -> None:
        """Send a gripper command to slave ``serial`` (it acts from the next cycle on).

        Raises:
            BusError: The slave has no gripper, or does not answer.
            ConfigurationError: ``command`` is not a :class:`~modman.control.gripper.GripperCommand`
                or its values are outside the gripper's range.
        """
        if not isinstance(command, GripperCommand):
            raise ConfigurationError(f"command must be a GripperCommand, got {type(command).__name__}")
        command.apply(self._gripper(serial).controller)

    def gripper_state(self, serial: str) -> GripperState:
        """What gripper slave ``serial`` reports (its sensors, as of the last cycle).

        Raises:
            BusError: The slave has no gripper, or does not answer.
        """
        return self._gripper(serial).state()

    def joint_angles(self) -> Mapping[Key, float]:
        """True joint angle of every module joint, connected or loose, per (serial, module joint)."""
        out = dict(self._angles)
        q = self.hardware.q_true
        for k, key in enumerate(self._keys):
            out[key] = float(q[k])
        return out


def _check_serial(serial: object, what: str) -> None:
    """A module serial is a non-empty string (it names the slave in every message)."""
    if not isinstance(serial, str) or not serial:
        raise BusError(f"{what} must be a non-empty string, got {serial!r}")
