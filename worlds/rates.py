"""How finely the simulation steps its physics: the rates, solver iterations and tolerances PyBullet is
given each tick, and what was tried and why not (worlds/sim.py picks among them each tick; the figures
come from bench/bench_sim.py, bench/bench_ground.py and bench/bench_missions.py)."""

from __future__ import annotations

PHYSICS_SUBSTEPS = 2
"""Physics steps per 100 Hz control tick while the robot touches or nears anything (200 Hz), but for
the wheels (WHEEL_SUBSTEPS). One (100 Hz, 50 iterations) would halve a walk's physics, but the walk
fails: seeds 0, 1 walked 0.0358 and 0.0299 m/s against 0.0434 and 0.0439 at two (bench/bench_ground.py's
figures). Rejected."""
AIR_SUBSTEPS = 1
"""Physics steps per tick while nothing is within CONTACT_MARGIN of the robot: a free multibody
under thrust integrates at 100 Hz with the same hover figures (bench/bench_sim.py compares them),
where contacts and the loaded standing posture need 200 Hz. Flying with an object in the hands and
nothing else near (the held plate neither loose nor "near"), at 100 Hz and 50 iterations: place_on_wall
seeds 0–2 all succeed with physics −23 % and the run's CPU −13 %, but the plate drifts in the hand
3.5–3.8 mm on average (max 5.8–9.6) against 1.2–2.1 (max 2.3–3.1) at 200 Hz, its placement error
1.6–9.8 against 4.9–8.0 mm (the plate's position in the left finger's frame against its position at
the grasp, each tick it was held). Rejected, as SOLVER_ITERATIONS' 20 while holding was."""
CONTACT_MARGIN = 0.05
"""m, distance to another body below which the robot is stepped at the contact rate."""
CLEAR_RANGE = 0.25
"""m, with nothing this close the proximity check is skipped for as many ticks as the gap to
CONTACT_MARGIN takes to close at the robot's speed plus OTHERS_SPEED (bench/bench_sim.py)."""
OTHERS_SPEED = 2.0
"""m/s, bound on how fast another body approaches the robot on its own (a loose object seen faster
voids the proximity check's skip)."""
LOOSE_SPEED = 0.05
"""m/s, a loose object (a world object with mass: a box, the plate) moving faster than this is stepped
at the contact rate and iterations or finer wherever the robot is. Keyed on the robot alone, the plate
that slides off the wall in place_on_wall's adhesive_weak scenario fell at the free-flight ones and a
corner went 8.5 cm into the floor (at the contact rate 3.7 cm); now 3 mm."""
LOOSE_TRAVEL = 0.1
"""Fraction of a moving loose object's thinnest size it may travel in one physics step (0.25: the
plate's corner 2.2 cm into the floor; a box of 0.12 m dropped 1.4 m: 8 mm, 1.6 cm at 200 Hz)."""
LOOSE_SUBSTEPS_MAX = 8
"""Physics steps per tick at most for a fast loose object (800 Hz)."""
ROBOT_RADIUS = 0.5
"""m, bound on any collision shape's distance from the CoG frame (turning sweeps links at ω × this)."""
SOLVER_ITERATIONS = 50
"""Fewer let the 26 position-controlled joints sag, and below 20 the standing robot falls. Tried with
sphere wheels (bench/bench_ground.py, seeds 0–2): 40 iterations make a contact step ~12 % cheaper but
walk 2.3 % slower (0.0427 ± 0.0007 against 0.0437 ± 0.0002 m/s, 0.286 against 0.292 m), 30 walk
29 % slower (0.0312 m/s); the wheel figures did not move (contact RMS 0.319, 0.323 against 0.320 N).
Rejected: the walk is where the joints carry the most load. PyBullet's other solvers, per standing step
at 50 iterations (bench/bench_sim.py's body, median of 5 interleaved blocks): MLCP Dantzig 472 against
548 µs, but bench/bench_ground.py seeds 0–2 walked 0.0425 ± 0.0011 against 0.0437 ± 0.0002 m/s, drove
with contact RMS 0.469 against 0.330 N and failed one multimodal run of three: rejected. MLCP PGS (503
µs) and pyramid friction (enableConeFriction=0, 528 µs) were not tried for fidelity. Nor does moving
iterations to the joints help (numNonContactInnerIterations: inner passes over the non-contact rows in
each outer one; bench/bench_ground.py seeds 0, 1): 20 × 2 (a standing step 0.83× the cost) walked 1 of 2
at 0.0288 m/s, 15 × 3 (0.64×) and 10 × 5 (0.67×) 0 of 2, against 0.0437 ± 0.0003 m/s at 50 × 1."""
AIR_SOLVER_ITERATIONS = 5
"""Solver iterations in free flight holding nothing, where the joints carry no load: a hovering physics
step costs ~0.5× that at 50, and the hover RMS figures of seeds 0, 1 are the same to 0.1 mm / 0.1 mrad
(bench/bench_sim.py, bench/bench_missions.py). 10 → 5: the free-flight step −6 % (208 against 222 µs,
median of 25 interleaved blocks), hover and waypoints RMS and max figures of seeds 0, 1 the same to
0.1 mm / 0.1 mrad (e.g. hover seed 0 [0.0006, 0.0005, 0.0047] m / [0.0078, 0.0104, 0.0016] rad both);
3 saves nothing more (207 µs)."""
WHEEL_SUBSTEPS = 1
"""Physics steps per tick on the wheels holding nothing (100 Hz). bench/bench_ground.py, seeds 0–5, 2 → 1
substeps (both at WHEEL_SOLVER_ITERATIONS): wheel speed 0.682 → 0.687 m/s, max pitch 0.025 → 0.024 rad,
contact RMS 0.341 ± 0.026 → 0.329 ± 0.017 N (at 50 iterations and 200 Hz: 0.681 m/s, 0.025 rad, 0.341
± 0.031 N); the legs' servo error 0.007° → 0.025° mean, 0.076° max (wheel_drive seed 0); the scenario
tests pass. wheel_drive's ticks 7.6–8.3 → 10.0–10.2× real time in CPU time (bench/bench_sim.py
--mission missions/wheel_drive.yaml). The transforms onto and off the wheels stay at 200 Hz (the
mode is ``wheel`` only once the robot is on them). Holding an object keeps the contact rate: 1 substep
there (50 iterations) made transport's ticks ~20 % cheaper, but seeds 0–2 drove with contact RMS 0.501,
0.351, 0.321 against 0.370, 0.349, 0.366 N, top speed 0.397–0.415 against 0.379–0.388 m/s and the box
shaking in the hands 1.5× as much per tick (0.035–0.049 against 0.024 mm). Rejected."""
WHEEL_SOLVER_ITERATIONS = 20
"""Solver iterations on the wheels holding nothing: the legs hold one posture there while the rotors
carry ~85 % of the weight (28 of 33 N), so they carry little. bench/bench_ground.py, seeds 0–2, 50 → 20:
wheel speed 0.680 → 0.682 m/s, max pitch 0.027 → 0.026 rad, contact RMS 0.320 ± 0.019 → 0.323 ± 0.011
N, the walk figures unchanged (the walk stays at SOLVER_ITERATIONS); wheel_drive's physics per tick
−25 % (bench/bench_sim.py --mission missions/wheel_drive.yaml, 1172–1350 against 935–959 µs). 15 and 10
raise the contact RMS to 0.329 and 0.338 N: not taken. The legs' servos follow their goals as well:
0.002° → 0.007° mean, 0.008° → 0.018° max error over the drive (wheel_drive seed 0). Holding an object
keeps SOLVER_ITERATIONS: 20 there cut place_on_wall's physics 20–35 % but let the plate drift in the
hand 2.8–3.1 mm on average instead of 1.6–2.0 (seeds 0, 1; 10 iterations: 6 mm). Rejected."""
CONTACT_BREAKING_THRESHOLD: float | None = None
"""m, PyBullet's contactBreakingThreshold (None: its default 0.02; a Bullet global, whatever the client).
Tried and left at the default: 0.005 makes a standing step ~1.5 % cheaper and walks 4 % slower (0.0417
against 0.0434 m/s, seeds 0, 1); 0.001 fails walk seed 1. Not filtering either: turning off all but
the feet and wheels against the floor saves ~4 % of a standing step, and a fall would go through it; nor
the robot's link pairs out of the broadphase (a collision group and mask of their own): standing
546 against 523 µs, hovering 173 against 180 µs a step, within the machine's noise."""
_BREAKING_THRESHOLD = 0.02 if CONTACT_BREAKING_THRESHOLD is None else CONTACT_BREAKING_THRESHOLD
"""m, the distance up to which PyBullet keeps a contact point (its default, or the one set)."""
SOLVER_RESIDUAL = 1e-4
"""Stop iterating once the constraint residual is below this (PyBullet's default 1e-7 costs 40 %). Looser
saves little, for the loaded joints rarely let the iterations stop early: 1e-3 and 1e-2 make a standing
step 546 and 534 against 554 µs (median of 5 blocks of 200), walk seeds 0, 1 the same to 0.2 mm and
0.1 N of thrust; not taken. Nor fewer contact points: the heel wheels' 4 of a standing robot's 11
(redundant with the soles' heel corners while the sole is flat) off against the floor make a standing
step 466 against 503 µs, −7 %, and the wheels must touch the moment a foot tips toe-up; not tried."""
