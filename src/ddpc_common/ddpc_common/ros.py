"""rclpy for the whole project: initialisation (on loopback unless the user chose a network), the QoS of every
ddpc endpoint, and the executor that spins nodes until each has finished.

The executor is rclpy's SingleThreadedExecutor for nodes whose subscriptions attribute each message to its
writer (the executables, tools, in-process stacks: a few nodes per process), and rclpy's EventsExecutor
(callbacks from rcl's events, no wait set rebuilt per spin) for containers of hundreds of nodes, whose
subscriptions are plain (node_base.DdpcNode, ``attributed``; attributed.py says why). A node that finished
its run leaves once its readers acknowledged what it wrote (or after LINGER s), so the other nodes of a
container keep running meanwhile.
"""

from __future__ import annotations

import atexit
import contextlib
import heapq
import itertools
import os
import signal
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .dds import apply_loopback_defaults
from .qos import QUEUE_DEPTH, READER_DEPTH


def qos(depth: int | None) -> QoSProfile:
    """RELIABLE, VOLATILE, KEEP_LAST(depth), or KEEP_ALL for ``depth=None`` (a recorder)."""
    if depth is None:
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


WRITER_QOS = qos(QUEUE_DEPTH)
# lockstep: every sample reaches every reader, a recorder that lags behind the loop included. Fast DDS evicts
# the oldest sample of a full KEEP_LAST history even if a reader has not acknowledged it (Cyclone DDS kept it
# until acknowledged); waiting for the acknowledgements instead stalls a sample for a heartbeat period (3 s)
# about once in fifty here.
LOCKSTEP_WRITER_QOS = qos(None)
READER_QOS = qos(READER_DEPTH)
RECORDER_QOS = qos(None)


def init(args: list[str] | None = None, own_signals: bool = False) -> None:
    """``rclpy.init`` once per process, on loopback unless the user chose a discovery range (dds.py).

    ``args``: the ROS command line (``--ros-args ...``); a tool's process (recorder, echo, setpoint) takes
    its SROS2 enclave from ``DDPC_ENCLAVE``. ``own_signals`` (the executables): rclpy installs no SIGINT or
    SIGTERM handler, which would shut the context down before the node logs its last line to ``/rosout``;
    :meth:`NodeExecutor.spin_until_interrupted` handles them."""
    if rclpy.ok():
        return
    apply_loopback_defaults()
    if args is None and os.environ.get("DDPC_ENCLAVE"):
        args = ["ddpc", "--ros-args", "--enclave", os.environ["DDPC_ENCLAVE"]]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO if own_signals else SignalHandlerOptions.ALL)
    atexit.register(rclpy.try_shutdown)


def acknowledged(node, timeout: float = 0.0) -> bool:
    """True once every matched reader acknowledged what ``node``'s publishers wrote (waiting up to ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    return all(publisher.wait_for_all_acked(Duration(nanoseconds=int(1e9 * max(0.0, deadline - time.monotonic()))))
               for publisher in node.publishers)


def unacknowledged(node) -> list[str]:
    """The topics of ``node``'s publishers that a matched reader has not acknowledged everything on yet."""
    return [publisher.topic_name for publisher in node.publishers if not publisher.wait_for_all_acked(Duration())]


class NodeExecutor:
    """Spins nodes until all of them finished (``node.done``), on one ``EventsExecutor``.

    A node that finished gets no more callbacks, and leaves once every reader acknowledged what it wrote, or
    after LINGER s: its last messages are delivered, also to a reader that is slow, while the other nodes of
    the process keep running. Its entities
    are destroyed at :meth:`shutdown`: destroying endpoints in a participant with thousands of them takes
    milliseconds each, and at the end of a fleet run delayed the loops still running. A node that keeps
    every sample (a recorder, ``keeps_all``) is destroyed at the next spin, as its readers would otherwise
    keep filling. The nodes' periodic duties (``DdpcNode.every``: the writer check, health) run here when they
    are due, from a heap of the nodes by their next due time, not on a timer per duty and node, nor in a pass
    over all the nodes every CHECK_PERIOD s (a container of 100 idle loops: 0.33 ms/s of CPU per loop with the
    pass, 0.26 with the heap, of which the duties' own work is about 0.1).
    """

    # s a finished node waits for its readers' acknowledgements: longer than DDS takes to unmatch a reader whose
    # process died (Fast DDS's lease, 20 s by default). With 1 s, a worker starved of CPU for a second at the end
    # of a fleet run lost the last messages of the other workers' nodes, which had exited, and waited for them
    # for ever (tests/nodes/test_fleet.py: a stalled worker).
    LINGER = 30.0
    # s between two looks at which nodes finished (on the EventsExecutor): a look visits every node, and at 20 a
    # second it cost a container of 100 loops at Ts = 5 s 0.15 ms of CPU per loop-sample; a node leaves this
    # much later at most
    CHECK_PERIOD = 0.25
    DUTY_GRACE = 0.01  # s: duties due this soon run with the ones due now (one heap visit per node for both)

    def __init__(self, *nodes, events: bool = False):
        init()
        self.events = events
        self._executor = EventsExecutor() if events else SingleThreadedExecutor()
        self.nodes = []
        self._finishing: dict[int, float] = {}  # id(node) -> monotonic time it leaves at the latest
        self._next_check = 0.0  # monotonic time of the next look at which nodes finished
        self._retired: list = []  # nodes off the executor, destroyed at shutdown
        self._destroy_after_spin: list = []  # retired nodes to destroy at the next spin (keep-all readers)
        self._due: list[tuple[float, int, object]] = []  # heap of (monotonic time a duty is due, order, node)
        self._order = itertools.count()  # breaks ties between equal due times (nodes do not compare)
        for node in nodes:
            self.add_node(node)

    def add_node(self, node) -> None:
        if self.events and getattr(node, "attributed", False):
            raise ValueError(f"{node.get_name()} subscribes with its writers attributed (attributed.py), which "
                             "Jazzy's EventsExecutor does not run safely: build it with attributed=False, or spin "
                             "it on NodeExecutor(events=False)")
        if hasattr(node, "adopt_duties"):
            node.adopt_duties()
            self._schedule_duties(node, time.monotonic())
        self.nodes.append(node)
        self._executor.add_node(node)

    def spin_once(self, timeout: float = 0.1) -> None:
        try:
            self._executor.spin_once(timeout_sec=timeout)
        except ExternalShutdownException:
            for node in self.nodes:
                node.done = True
        for node in self._destroy_after_spin:
            self._retired.remove(node)
            node.destroy_node()
        self._destroy_after_spin = []
        now = time.monotonic()
        while self._due and self._due[0][0] <= now + self.DUTY_GRACE:
            node = heapq.heappop(self._due)[2]
            if not node.done:  # a finished node (retired, or soon) has no duties left
                self._schedule_duties(node, now)
        if self.events and now < self._next_check:
            return  # a container's thousand nodes are looked at every CHECK_PERIOD s, not at every callback
        self._next_check = now + self.CHECK_PERIOD
        for node in [n for n in self.nodes if n.done]:
            if id(node) not in self._finishing:
                self._executor.remove_node(node)
                self._finishing[id(node)] = now + self.LINGER
            if not rclpy.ok() or acknowledged(node):
                self._retire(node)
            elif now >= self._finishing[id(node)]:
                node.get_logger().info(f"not every reader acknowledged within {self.LINGER:g} s (reader gone?): "
                                       f"{', '.join(unacknowledged(node))}")
                self._retire(node)

    def _schedule_duties(self, node, now: float) -> None:
        """Run ``node``'s duties due by ``now`` (and DUTY_GRACE); put it back on the heap at its next due time."""
        due = node.run_due_duties(now + self.DUTY_GRACE)
        if due is not None:
            heapq.heappush(self._due, (due, next(self._order), node))

    def _retire(self, node) -> None:
        """Take a node off the executor; destroy it at the next spin if it keeps every sample, else once the
        executor shuts down. (The EventsExecutor lets go of a removed node's entities only in its next spin:
        destroying them before that crashes it.)"""
        if self._finishing.pop(id(node), None) is None:
            self._executor.remove_node(node)
        self.nodes.remove(node)
        self._retired.append(node)
        if getattr(node, "keeps_all", False):
            self._destroy_after_spin.append(node)

    def shutdown(self) -> None:
        """Retire every node and destroy them all (for ``finally`` blocks); a node that finished first gets
        the rest of its LINGER for its readers' acknowledgements."""
        now = time.monotonic()
        for node in list(self.nodes):
            if node.done and rclpy.ok():
                acknowledged(node, self._finishing.get(id(node), now + self.LINGER) - now)
            self._retire(node)
        self._executor.shutdown()
        for node in self._retired:
            node.destroy_node()
        self._retired, self._destroy_after_spin = [], []

    def spin(self) -> None:
        while self.nodes:
            self.spin_once()

    def spin_until_interrupted(self) -> int:
        """``spin()`` for a command's main, until every node is done or a SIGINT (Ctrl-C) or SIGTERM asks the
        process to stop: 0, or the number of that signal. The nodes stay up until the caller has logged
        their last line (it reaches ``/rosout``: the context is still valid)."""
        with stop_requests((signal.SIGINT, signal.SIGTERM)) as asked:
            try:
                while self.nodes and not asked:
                    self.spin_once()
            except KeyboardInterrupt:  # a SIGINT handler of someone else's raised it
                asked.append(signal.SIGINT)
        return asked[0] if asked else 0


@contextlib.contextmanager
def stop_requests(numbers=(signal.SIGINT,)):
    """The signals ``numbers`` received meanwhile, noted in the yielded list instead of acted on, for a loop
    that spins to look at between two spins. rclpy's own SIGINT handler shuts the context down under a spin
    (the next spin raises RCLError), and Python's KeyboardInterrupt can land in a ``__del__`` and be lost.
    Outside the main thread (where Python delivers signals) nothing is installed."""
    asked: list[int] = []
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for number in numbers:
            previous[number] = signal.signal(number, lambda received, _frame: asked.append(received))
    try:
        yield asked
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)
