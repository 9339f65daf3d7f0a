"""How many threads the many-body kernels use, stretch by stretch: more than one only where it pays.

The kernels synchronise their threads twice a step (after the pair pass and after the particle pass).
On an idle machine two threads are faster above a few thousand particles, but when another process holds
a core, a descheduled worker makes each barrier wait for the scheduler's next time slice: DENSE20K on two
threads once took 8x its one-thread time with one core busy. So the engine runs in stretches that end at
multiples of :data:`CHUNK` steps of the global step count (the same boundaries whatever the thread count
or the timing, so the trajectory and every tally are the same: the kernels' sums are in block order),
times each stretch, and uses the thread count with the lower measured wall time per particle-step.

Policy (:class:`ThreadChooser`): start on all threads; after the first timed stretch try one thread for a
stretch; then keep the faster. The one not in use is tried again after ``interval`` stretches, an
interval that doubles (up to :data:`MAX_INTERVAL`) each time the try confirms the choice, times the
try's cost over the current one (up to :data:`MAX_RATIO`: a try that took 8x as long is made 8x as
rarely; so once settled, tries cost at most a few per cent, and a freed core is found again within
MAX_INTERVAL x MAX_RATIO stretches), and is reset when the choice changes; and a stretch on the current
count slower than the other's last measurement switches at once (a core that became busy). Stretches shorter than :data:`MIN_TIMED` steps (cut by a neighbour-list
rebuild or the end of a call) are not timed.
"""
from .jit import load_numba

CHUNK = 50               # steps per stretch (a try of a thread count that collapses costs one stretch)
MIN_TIMED = 10           # shorter stretches are not timed (too noisy)
FIRST_INTERVAL, MAX_INTERVAL, MAX_RATIO = 4, 64, 8.0


class ThreadChooser:
    """Chooses between ``most`` threads and one for each stretch of steps, from measured wall times."""

    def __init__(self):
        self.cost = {}               # thread count -> last measured seconds per particle-step
        self.current = None
        self.trying = False          # the current stretch is a try of the count not in use
        self.interval = FIRST_INTERVAL
        self.since = 0               # stretches since the last try
        self.most = 1
        self.size = 1

    def begin(self, step, remaining, most, size):
        """Steps of the next stretch (to the next multiple of CHUNK), and set numba's thread count for it.
        ``most`` is the largest thread count allowed, ``size`` the live particle count."""
        self.most, self.size = max(1, int(most)), max(1, int(size))
        if self.most == 1:
            self.current, self.trying = 1, False
        else:
            if self.current not in (1, self.most):
                self.current = self.most
            other = 1 if self.current == self.most else self.most
            self.trying = (self.current in self.cost and other not in self.cost) or self.since >= self.interval
            if self.trying:
                self.since = 0
        load_numba().set_num_threads(self.thread_count())
        return min(remaining, CHUNK - step % CHUNK)

    def thread_count(self):
        if self.trying:
            return 1 if self.current == self.most else self.most
        return self.current

    def end(self, steps, seconds):
        """Record a finished stretch of ``steps`` steps that took ``seconds``; choose for the next one."""
        used = self.thread_count()
        if self.most == 1 or steps < MIN_TIMED:
            self.trying = False
            return
        self.cost[used] = seconds / (steps * self.size)
        other = 1 if self.current == self.most else self.most
        if self.trying:
            if self.cost[used] < self.cost[self.current]:
                self.current, self.interval = used, FIRST_INTERVAL     # the try won: switch
            else:   # the choice holds: try less often, and the costlier the try, the less often
                ratio = min(max(self.cost[used] / self.cost[self.current], 1.0), MAX_RATIO)
                self.interval = min(2 * self.interval, MAX_INTERVAL) * ratio
        elif other in self.cost and self.cost[self.current] > self.cost[other]:
            self.current, self.interval = other, FIRST_INTERVAL        # the current count became slower
        self.trying = False
        self.since += 1
