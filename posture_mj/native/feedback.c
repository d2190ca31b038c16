/* posture_mj.feedback: state-feedback laws inside MuJoCo's step.
 *
 * An actuator plugin (mjPLUGIN_ACTUATOR; also a position-stage sensor plugin, for the applied
 * mode below).  One instance drives n joint actuators (those whose
 * actuator_plugin is the instance, in actuator-id order); each actuator's joint comes from its
 * transmission (actuator_trnid), never from names, so `attach`-ed replicas of a model (which
 * copy the instance config verbatim) each drive their own joints.  Per actuator i:
 *
 *     actuator_force[a_i] = ctrl[a_i] + u_i
 *
 * with z = (q_0 .. q_{n-1}, v_0 .. v_{n-1}) the joints' positions and velocities and u the
 * feedback law, recomputed every `hold` physics steps and held in the plugin state in between
 * (a zero-order hold at the control rate).  The step counter is k = round(d->time / timestep):
 * the feedback is recomputed from the current state when k % hold == 0 (every mj_forward at
 * such a step gives the same value, so extra forwards change nothing).  Laws:
 *
 *   law 0 "linear":  u = G z + c,  G (n x 2n, row-major), c (n): ctrl units.
 *   law 1 "onoff":   Chow & Jacobson eqs (14)/(15)/(38) on (theta, psi) = (q_0, q_1):
 *       u1 = -k theta' - [omega1^2 + gamma c0 g + 2 c0 g0 sat(theta theta')] theta, same for psi,
 *       F = A (u1, u2[, -phi_k phi - phi_d phi'])   (paper moments),
 *       ctrl_i = (sum_k PT[i][k] F_k) / gear_i.
 *
 * The arithmetic is the same IEEE sequence as the Python controllers (posture_mj_controllers:
 * state_feedback's ColumnCombination, onoff_pd.paper_controls + ctrl_from_forces): products
 * and sums in the same order, zero coefficients skipped, no fused multiply-add (the build uses
 * -ffp-contract=off).
 *
 * Delay (config "slots" > 0): the output acts `delay` seconds late, u(t) = law(t - delay),
 * exactly as posture_mj.controllers.Delayed: at each update the law's output is queued with
 * its time t_k = k * timestep, and the output is the newest queued one with
 * t <= t_k - delay + 1e-9 (the first one, from t = 0, until `delay` has elapsed: a constant
 * initial history).  The queue is a ring of `slots` entries in the plugin state, which
 * must hold the updates of one delay plus two (the engine sizes it from the control
 * period).  An update is queued once per step number (k_last), so extra forwards at an
 * update step change nothing here either.
 *
 * Applied mode (config "mode" = "applied"): the same law, computed in MuJoCo's position
 * sensor stage (the plugin is also a sensor plugin, needstage mjSTAGE_POS: it reads only
 * qpos, qvel, ctrl and time), writes the generalised forces
 *
 *     qfrc_applied[dof_i] = gear_i * (ctrl[a_i] + u_i)
 *
 * instead of actuator_force, so that the model can step with MuJoCo's actuation stage
 * disabled (about a tenth of a DIP step), exactly as the engine's Python path does for plain
 * joint motors (posture_mj.rollout.packing.direct_joint_forces: gear * ctrl into
 * qfrc_applied).  The model's other applied forces are the caller's (the engine writes the
 * base forces); the driven dofs' entries are overwritten at every forward.  In the default
 * "actuator" mode the sensor-stage call does nothing; in applied mode the actuator-stage call
 * (only with actuation enabled) writes zero forces, so ctrl acts once, through qfrc_applied.
 * Applied mode needs the sensor stage: init warns when mjDSBL_SENSOR is set.
 *
 * Noise (config "noise" = m > 0): additive white noise f = B xi drawn inside the step, xi m
 * standard normal variates per physics step from a per-group SFC64 stream whose 256-bit state
 * lives in the plugin state (bit for bit, as four 64-bit words), drawn by numpy's own
 * random_standard_normal (libnpyrandom, linked statically), so the variates are those that
 * numpy.random.Generator(SFC64).standard_normal gives for the same state.  f is the
 * accumulation of posture_mj.rollout.linalg.apply_matrix (zero coefficients skipped, an all
 * zero row gives 0.0), drawn once per step number (k_noise), so extra forwards draw nothing.
 * The force becomes ctrl + (u + f) (applied: gear * (ctrl + (u + f))); the delay line delays
 * u, not f.  Built without libnpyrandom (POSTURE_MJ_NO_NOISE), init refuses noise > 0.
 *
 * Platform (config "platform" = nb > 0, applied mode only): the white-noise base acceleration
 * of posture_mj.perturbations.WhiteNoise drawn in the step, nb variates per step from a second
 * per-group SFC64 stream (the path's platform stream), acc_b = xi_b s1_b (s1 = sigma /
 * sqrt(dt), 0 for an undriven base joint), and written as the base force
 * qfrc_applied[dof] = gear (acc_b s2_b) (s2: PrescribedBase.scale) on the joint of the
 * actuator at offset_b from the group's first law actuator, once per step number, before the
 * law's forces; the engine then feeds no input at all.
 *
 * Groups: one instance may drive `groups` groups of n actuators (its actuators in id order,
 * n consecutive ones per group), each with its own state; the engine uses one instance per
 * simulation with one group per replica (a plugin instance costs MuJoCo a dispatch per
 * pipeline stage, so one per replica would cost more than the law itself).
 *
 * Config attributes (all optional except n): n (actuators per group), groups (default 1),
 * law ("linear" or
 * "onoff"), hold (steps, default 1), params (space-separated numbers: linear G then c; onoff
 * omega1 omega2 k g0 gamma c0 gravity inertia phi_k phi_d, then PT (n x n), then gear (n)),
 * slots and delay, mode, noise, platform (above).
 * Missing params are zeros (a law with zero gains; the engine writes them into the state).
 *
 * Plugin state (per group of an instance, per MjData; written by the engine for per-path
 * parameters), groups one after the other:
 *   [0, n)         held feedback u
 *   n              hold (steps, as a number)
 *   n + 1 ...      params (np, as in the config)
 *   then, with slots > 0: delay (s), k_last, count, head, and the ring: slots entries of
 *                  [t, u (n)]
 *   then, with noise m > 0: k_noise, the SFC64 state (4 words stored as 4 mjtNum slots),
 *                  B (n x m, row-major), f (n)
 *   then, with platform nb > 0: k_platform, the SFC64 state (4 words), and per base joint
 *                  [offset, s1, s2, acc]
 * reset copies the config into every group's state (delay from the config attribute
 * "delay") and zeroes u and the queue.
 */

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#define PLUGIN_NAME "posture_mj.feedback"
#define LAW_LINEAR 0
#define LAW_ONOFF 1
#define ONOFF_SCALARS 10
#define MAX_N 32

static const char* const kAttributes[] = {"n", "groups", "law", "hold", "params", "slots",
                                          "delay", "mode", "noise", "platform"};

#ifndef POSTURE_MJ_NO_NOISE
#include "numpy/random/bitgen.h"
/* numpy's ziggurat (numpy/random/lib/libnpyrandom.a) */
double random_standard_normal(bitgen_t* bitgen_state);

/* numpy's SFC64 (numpy/random/src/sfc64): the 64-bit output and its double */
static inline uint64_t rotl64(uint64_t value, unsigned int rot) {
  return (value << rot) | (value >> ((-rot) & 63));
}
static inline uint64_t sfc64_step(uint64_t* s) {
  const uint64_t tmp = s[0] + s[1] + s[3]++;
  s[0] = s[1] ^ (s[1] >> 11);
  s[1] = s[2] + (s[2] << 3);
  s[2] = rotl64(s[2], 24) + tmp;
  return tmp;
}
static uint64_t sfc64_next64(void* st) { return sfc64_step((uint64_t*)st); }
static uint32_t sfc64_next32(void* st) { return (uint32_t)(sfc64_step((uint64_t*)st) >> 32); }
static double sfc64_double(void* st) {
  return (double)(sfc64_step((uint64_t*)st) >> 11) * (1.0 / 9007199254740992.0);
}

/* numpy's own draw from SFC64 state words s */
static double numpy_normal(uint64_t* s) {
  bitgen_t bitgen = {.state = s, .next_uint64 = sfc64_next64, .next_uint32 = sfc64_next32,
                     .next_double = sfc64_double, .next_raw = sfc64_next64};
  return random_standard_normal(&bitgen);
}

/* The ziggurat's fast path inline (numpy's random_standard_normal returns there 99.3% of the
 * time: x = rabs * wi[idx] with sign, if rabs < ki[idx]); else numpy's own function from the
 * same generator state.  numpy's tables (wi_double, ki_double) are static in its library, so
 * zig_probe() reads them back from its random_standard_normal at load (a bit generator that
 * returns chosen words), then checks the fast path against numpy's function over 20000
 * draws; zig_ready stays 0 (numpy's function for every draw) if anything differs. */
static double zig_w[256];
static uint64_t zig_k[256];
static int zig_ready = 0;

typedef struct {
  uint64_t first; /* the word of the first draw; then 0 (idx 0, rabs 0: a fast return) */
  int calls;
  int doubles;    /* next_double calls: the slow path */
} Probe;

static uint64_t probe_next64(void* st) {
  Probe* p = (Probe*)st;
  return p->calls++ == 0 ? p->first : 0;
}
static uint32_t probe_next32(void* st) { return (uint32_t)(probe_next64(st) >> 32); }
static double probe_double(void* st) {
  ((Probe*)st)->doubles++;
  return 0.5;
}

/* numpy's draw for the word with table index idx, positive sign and mantissa rabs; slow:
 * whether it left the fast path; once: whether it used that word alone (no second word) */
static double probe(int idx, uint64_t rabs, int* slow, int* once) {
  Probe p = {((rabs << 1) << 8) | (uint64_t)idx, 0, 0};
  bitgen_t b = {.state = &p, .next_uint64 = probe_next64, .next_uint32 = probe_next32,
                .next_double = probe_double, .next_raw = probe_next64};
  double x = random_standard_normal(&b);
  *slow = p.doubles > 0 || p.calls > 1;
  *once = p.calls == 1;
  return x;
}

static inline int zig_fast(uint64_t r, double* x) {
  int idx = (int)(r & 0xff);
  r >>= 8;
  uint64_t rabs = (r >> 1) & 0x000fffffffffffffULL;
  double v = (double)rabs * zig_w[idx];
  if (r & 0x1) v = -v;
  *x = v;
  return rabs < zig_k[idx];
}

/* a standard normal variate from SFC64 state words s, as numpy draws it */
static inline double normal(uint64_t* s) {
  if (zig_ready) {  /* the next state in locals, kept only when the fast path accepts */
    uint64_t t[4] = {s[0], s[1], s[2], s[3]};
    double x;
    if (zig_fast(sfc64_step(t), &x)) {
      memcpy(s, t, sizeof(t));
      return x;
    }
  }
  return numpy_normal(s); /* the slow path: numpy's function from the same state */
}

static void zig_probe(void) {
  const uint64_t top = 1ULL << 52; /* rabs has 52 bits */
  for (int idx = 0; idx < 256; idx++) {
    int slow = 0, once = 0;
    /* 1 * wi[idx]: the fast path's x, or (idx > 0) the x the wedge test accepts */
    zig_w[idx] = probe(idx, 1, &slow, &once);
    if (!once || (slow && idx == 0)) return;
    probe(idx, 0, &slow, &once);
    if (slow) { /* ki[idx] = 0: never the fast path */
      zig_k[idx] = 0;
      continue;
    }
    uint64_t lo = 0, hi = top; /* ki = the smallest rabs that leaves the fast path */
    while (hi - lo > 1) {
      uint64_t mid = lo + (hi - lo) / 2;
      probe(idx, mid, &slow, &once);
      if (slow) hi = mid; else lo = mid;
    }
    zig_k[idx] = hi;
  }
  uint64_t a[4] = {0x9e3779b97f4a7c15ULL, 0xbf58476d1ce4e5b9ULL, 0x94d049bb133111ebULL, 1};
  uint64_t b[4];
  memcpy(b, a, sizeof(a));
  zig_ready = 1;
  for (int k = 0; k < 20000; k++) {
    double x = normal(a), y = numpy_normal(b);
    if (memcmp(&x, &y, sizeof(x)) != 0 || memcmp(a, b, sizeof(a)) != 0) {
      zig_ready = 0;
      return;
    }
  }
}
#define NOISE_BUILT 1
#else
#define NOISE_BUILT 0
#endif

/* per-MjData data: the instance's actuators and their joints' addresses */
typedef struct {
  int n;       /* actuators per group */
  int slots;   /* delay-line entries per group (0: no delay) */
  int groups;  /* groups (the engine: one per replica) */
  int law;
  int applied; /* mode "applied": qfrc_applied in the sensor stage */
  int noise;   /* normal variates per step (0: no noise block) */
  int platform; /* base joints with white noise drawn in the step (0: no platform block) */
  int* act;    /* n * groups actuator ids */
  int* qadr;   /* their joints' qpos addresses */
  int* dadr;   /* their joints' dof addresses */
} Instance;

static int config_int(const mjModel* m, int instance, const char* key, int dflt) {
  const char* s = mj_getPluginConfig(m, instance, key);
  if (!s || !*s) return dflt;
  return (int)strtol(s, NULL, 10);
}

static int config_law(const mjModel* m, int instance) {
  const char* s = mj_getPluginConfig(m, instance, "law");
  if (!s || !*s || strcmp(s, "linear") == 0) return LAW_LINEAR;
  if (strcmp(s, "onoff") == 0) return LAW_ONOFF;
  return -1;
}

static int n_params(int law, int n) {
  return law == LAW_LINEAR ? 2 * n * n + n : ONOFF_SCALARS + n * n + n;
}

static int config_mode(const mjModel* m, int instance) {
  const char* s = mj_getPluginConfig(m, instance, "mode");
  if (!s || !*s || strcmp(s, "actuator") == 0) return 0;
  if (strcmp(s, "applied") == 0) return 1;
  return -1;
}

/* the delay line's size: delay, k_last, count, head and the ring */
static int delay_size(int n, int slots) { return slots > 0 ? 4 + slots * (1 + n) : 0; }

/* the noise block's size: k_noise, the generator's 4 words, B and f */
static int noise_size(int n, int noise) { return noise > 0 ? 5 + n * noise + n : 0; }

/* the platform block's size: k_platform, the generator's 4 words, then per base joint its
 * actuator's offset, the two scales and this step's acceleration */
static int platform_size(int platform) { return platform > 0 ? 5 + 4 * platform : 0; }

/* state per group: u, hold, params, the delay line, the noise and platform blocks */
static int group_size(int law, int n, int slots, int noise, int platform) {
  return n + 1 + n_params(law, n) + delay_size(n, slots) + noise_size(n, noise) +
         platform_size(platform);
}

static int nstate(const mjModel* m, int instance) {
  int n = config_int(m, instance, "n", 0);
  int groups = config_int(m, instance, "groups", 1);
  int law = config_law(m, instance);
  int slots = config_int(m, instance, "slots", 0);
  int noise = config_int(m, instance, "noise", 0);
  int platform = config_int(m, instance, "platform", 0);
  if (n <= 0 || n > MAX_N || law < 0 || groups < 1 || slots < 0 || noise < 0 ||
      noise > MAX_N || platform < 0 || platform > MAX_N) {
    return 0;
  }
  return groups * group_size(law, n, slots, noise, platform);
}

static void reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  (void)data;
  int n = config_int(m, instance, "n", 0);
  int groups = config_int(m, instance, "groups", 1);
  int law = config_law(m, instance);
  if (n <= 0 || n > MAX_N || law < 0 || groups < 1) return;
  int slots = config_int(m, instance, "slots", 0);
  int noise = config_int(m, instance, "noise", 0);
  int platform = config_int(m, instance, "platform", 0);
  if (slots < 0 || noise < 0 || noise > MAX_N || platform < 0 || platform > MAX_N) return;
  int np = n_params(law, n), size = group_size(law, n, slots, noise, platform);
  memset(state, 0, sizeof(mjtNum) * (size_t)(groups * size));
  int hold = config_int(m, instance, "hold", 1);
  state[n] = hold < 1 ? 1 : hold;
  const char* s = mj_getPluginConfig(m, instance, "params");
  char* end = NULL;
  for (int i = 0; s && i < np; i++) {
    double v = strtod(s, &end);
    if (end == s) break;
    state[n + 1 + i] = v;
    s = end;
  }
  if (slots > 0) {
    const char* ds = mj_getPluginConfig(m, instance, "delay");
    state[n + 1 + np] = (ds && *ds) ? strtod(ds, NULL) : 0.0;
    state[n + 1 + np + 1] = -1.0;  /* k_last: no update queued yet */
  }
  if (noise > 0) {  /* no step drawn yet; zero generator state and B (the engine writes them) */
    state[n + 1 + np + delay_size(n, slots)] = -1.0;
  }
  if (platform > 0) {  /* no step drawn yet; zero generator state and scales (the engine's) */
    state[n + 1 + np + delay_size(n, slots) + noise_size(n, noise)] = -1.0;
  }
  for (int g = 1; g < groups; g++) {  /* every group starts from the config */
    memcpy(state + g * size, state, sizeof(mjtNum) * (size_t)size);
  }
}

static void free_instance(Instance* p) {
  if (!p) return;
  free(p->act);
  free(p->qadr);
  free(p->dadr);
  free(p);
}

static Instance* new_instance(int n, int groups) {
  Instance* p = (Instance*)calloc(1, sizeof(Instance));
  if (!p) return NULL;
  p->n = n;
  p->groups = groups;
  size_t total = (size_t)n * (size_t)groups;
  p->act = (int*)calloc(total, sizeof(int));
  p->qadr = (int*)calloc(total, sizeof(int));
  p->dadr = (int*)calloc(total, sizeof(int));
  if (!p->act || !p->qadr || !p->dadr) {
    free_instance(p);
    return NULL;
  }
  return p;
}

static int init(const mjModel* m, mjData* d, int instance) {
  int n = config_int(m, instance, "n", 0);
  int law = config_law(m, instance);
  if (n <= 0 || n > MAX_N) {
    mju_warning(PLUGIN_NAME ": config 'n' (actuators per instance) must be in 1..32");
    return -1;
  }
  if (law < 0) {
    mju_warning(PLUGIN_NAME ": config 'law' must be 'linear' or 'onoff'");
    return -1;
  }
  if (law == LAW_ONOFF && n != 2 && n != 3) {
    mju_warning(PLUGIN_NAME ": the onoff law drives 2 or 3 actuators (theta, psi[, phi])");
    return -1;
  }
  int groups = config_int(m, instance, "groups", 1);
  if (groups < 1) {
    mju_warning(PLUGIN_NAME ": config 'groups' must be a positive integer");
    return -1;
  }
  int slots = config_int(m, instance, "slots", 0);
  if (slots < 0 || slots == 1) {
    mju_warning(PLUGIN_NAME ": config 'slots' (delay line) must be 0 or at least 2");
    return -1;
  }
  int mode = config_mode(m, instance);
  if (mode < 0) {
    mju_warning(PLUGIN_NAME ": config 'mode' must be 'actuator' or 'applied'");
    return -1;
  }
  int noise = config_int(m, instance, "noise", 0);
  if (noise < 0 || noise > MAX_N) {
    mju_warning(PLUGIN_NAME ": config 'noise' (variates per step) must be in 0..32");
    return -1;
  }
  int platform = config_int(m, instance, "platform", 0);
  if (platform < 0 || platform > MAX_N) {
    mju_warning(PLUGIN_NAME ": config 'platform' (base joints) must be in 0..32");
    return -1;
  }
  if ((noise > 0 || platform > 0) && !NOISE_BUILT) {
    mju_warning(PLUGIN_NAME ": built without numpy's libnpyrandom: no in-step noise");
    return -1;
  }
  if (platform > 0 && mode != 1) {
    mju_warning(PLUGIN_NAME ": the in-step platform noise needs mode 'applied'");
    return -1;
  }
  if (mode == 1 && (m->opt.disableflags & mjDSBL_SENSOR)) {
    mju_warning(PLUGIN_NAME ": applied mode computes in the sensor stage, which this model "
                "disables: no feedback");
  }
  Instance* p = new_instance(n, groups);
  if (!p) return -1;
  p->law = law;
  p->slots = slots;
  p->applied = mode;
  p->noise = noise;
  p->platform = platform;
  int found = 0, total = n * groups;
  for (int a = 0; a < m->nu; a++) {
    if (m->actuator_plugin[a] != instance) continue;
    if (found == total) {
      found++;
      break;
    }
    int j = m->actuator_trnid[2 * a];
    if (m->actuator_trntype[a] != mjTRN_JOINT ||
        (m->jnt_type[j] != mjJNT_HINGE && m->jnt_type[j] != mjJNT_SLIDE)) {
      mju_warning(PLUGIN_NAME ": actuator %d must transmit to a hinge or slide joint", a);
      free_instance(p);
      return -1;
    }
    p->act[found] = a;
    p->qadr[found] = m->jnt_qposadr[j];
    p->dadr[found] = m->jnt_dofadr[j];
    found++;
  }
  if (found != total) {
    mju_warning(PLUGIN_NAME ": instance %d has %d actuators, its config says n x groups = %d",
                instance, found, total);
    free_instance(p);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)p;
  return 0;
}

static void destroy(mjData* d, int instance) {
  free_instance((Instance*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  const Instance* s = (const Instance*)src->plugin_data[instance];
  Instance* p = s ? new_instance(s->n, s->groups) : NULL;
  if (p) {
    size_t total = sizeof(int) * (size_t)s->n * (size_t)s->groups;
    p->law = s->law;
    p->slots = s->slots;
    p->applied = s->applied;
    p->noise = s->noise;
    p->platform = s->platform;
    memcpy(p->act, s->act, total);
    memcpy(p->qadr, s->qadr, total);
    memcpy(p->dadr, s->dadr, total);
  }
  dest->plugin_data[instance] = (uintptr_t)p;
}

/* sum_k c[k] x[k] in order k = 0, 1, ..., exact zeros of c skipped (the first term is the
 * product itself, an all-zero c gives 0.0): the accumulation of
 * posture_mj.rollout.linalg.apply_matrix / ColumnCombination */
static inline mjtNum accumulate(const mjtNum* c, const mjtNum* x, int count) {
  mjtNum y = 0.0;
  int first = 1;
  for (int k = 0; k < count; k++) {
    if (c[k] == 0.0) continue;
    if (first) {
      y = c[k] * x[k];
      first = 0;
    } else {
      y = y + c[k] * x[k];
    }
  }
  return y;
}

/* one term of accumulate: y (first: no term yet) plus c x, skipped for c == 0 */
#define ACCUMULATE_TERM(y, first, c, x) \
  do {                                   \
    if ((c) != 0.0) {                    \
      y = (first) ? (c) * (x) : y + (c) * (x); \
      first = 0;                         \
    }                                    \
  } while (0)

/* linear_law for n = 2, z = (q0, q1, v0, v1): accumulate unrolled (the same operations) */
static inline void linear2(const mjtNum* prm, mjtNum q0, mjtNum q1, mjtNum v0, mjtNum v1,
                           mjtNum* u) {
  for (int i = 0; i < 2; i++) {
    const mjtNum* g = prm + 4 * i;
    mjtNum y = 0.0;
    int first = 1;
    ACCUMULATE_TERM(y, first, g[0], q0);
    ACCUMULATE_TERM(y, first, g[1], q1);
    ACCUMULATE_TERM(y, first, g[2], v0);
    ACCUMULATE_TERM(y, first, g[3], v1);
    if (prm[8 + i] != 0.0) y = y + prm[8 + i];
    u[i] = y;
  }
}

/* u = G z + c, the accumulation of posture_mj.rollout.linalg.ColumnCombination */
static inline void linear_law(const Instance* p, int g, const mjData* d, const mjtNum* prm,
                              mjtNum* u) {
  int n = p->n, nz = 2 * n;
  const int* qadr = p->qadr + g * n;
  const int* dadr = p->dadr + g * n;
  if (n == 2) {  /* the DIP: the same accumulation, unrolled */
    linear2(prm, d->qpos[qadr[0]], d->qpos[qadr[1]], d->qvel[dadr[0]], d->qvel[dadr[1]], u);
    return;
  }
  mjtNum zz[2 * MAX_N];
  for (int i = 0; i < n; i++) {
    zz[i] = d->qpos[qadr[i]];
    zz[n + i] = d->qvel[dadr[i]];
  }
  const mjtNum* c = prm + n * nz;
  for (int i = 0; i < n; i++) {
    mjtNum y = accumulate(prm + i * nz, zz, nz);
    if (c[i] != 0.0) y = y + c[i];
    u[i] = y;
  }
}

/* Chow & Jacobson (14)/(15)/(38), then controls: onoff_pd.paper_controls + ctrl_from_forces */
static void onoff_law(const Instance* p, int g, const mjData* d, const mjtNum* prm,
                      mjtNum* u) {
  int n = p->n;
  const int* qadr = p->qadr + g * n;
  const int* dadr = p->dadr + g * n;
  mjtNum omega1 = prm[0], omega2 = prm[1], k = prm[2], g0 = prm[3], gamma = prm[4];
  mjtNum c0 = prm[5], gravity = prm[6], inertia = prm[7], phi_k = prm[8], phi_d = prm[9];
  const mjtNum* pt = prm + ONOFF_SCALARS;
  const mjtNum* gear = pt + n * n;
  mjtNum th = d->qpos[qadr[0]], ps = d->qpos[qadr[1]];
  mjtNum thd = d->qvel[dadr[0]], psd = d->qvel[dadr[1]];
  mjtNum c0g = c0 * gravity;
  mjtNum on_th = (th * thd >= 0.0) ? 1.0 : 0.0;  /* sat(theta theta'), eq (15) */
  mjtNum on_ps = (ps * psd >= 0.0) ? 1.0 : 0.0;
  mjtNum on_amp = 2.0 * c0 * g0;
  mjtNum u1 = -k * thd - (omega1 * omega1 + gamma * c0g + on_amp * on_th) * th;
  mjtNum u2 = -k * psd - (omega2 * omega2 + gamma * c0g + on_amp * on_ps) * ps;
  mjtNum f[3];
  f[0] = inertia * u1;
  f[1] = inertia * u2;
  if (n == 3) f[2] = -phi_k * d->qpos[qadr[2]] - phi_d * d->qvel[dadr[2]];
  for (int i = 0; i < n; i++) {
    u[i] = accumulate(pt + i * n, f, n) / gear[i];
  }
}

static inline void evaluate(const Instance* p, int g, const mjData* d,
                            const mjtNum* prm, mjtNum* u) {
  if (p->law == LAW_LINEAR) {
    linear_law(p, g, d, prm, u);
  } else {
    onoff_law(p, g, d, prm, u);
  }
}

/* the update at step k with a delay line (dl: delay, k_last, count, head, ring): queue the
 * law's output, drop the entries that are due, output the oldest kept (Delayed.__call__) */
static void delayed_update(const Instance* p, int g, const mjModel* m, const mjData* d,
                           const mjtNum* prm, mjtNum* dl, long step, mjtNum* u) {
  int n = p->n, slots = p->slots, width = 1 + n;
  int count = (int)dl[2], head = (int)dl[3];
  mjtNum* ring = dl + 4;
  if (count > 0 && (long)dl[1] == step) return;  /* this step's update is queued already */
  mjtNum t = (mjtNum)step * m->opt.timestep;
  if (count == slots) {  /* full (a ring sized too small): drop the oldest */
    head = (head + 1) % slots;
    count--;
  }
  mjtNum* entry = ring + ((head + count) % slots) * width;
  entry[0] = t;
  evaluate(p, g, d, prm, entry + 1);
  count++;
  mjtNum due = t - dl[0] + 1e-9;
  while (count > 1 && ring[((head + 1) % slots) * width] <= due) {
    head = (head + 1) % slots;
    count--;
  }
  memcpy(u, ring + head * width + 1, sizeof(mjtNum) * (size_t)n);
  dl[1] = (mjtNum)step;
  dl[2] = count;
  dl[3] = head;
}

#if NOISE_BUILT
/* this step's noise f = B xi into the block nz = [k_noise, generator (4), B (n x m), f (n)],
 * once per step number */
static inline void draw_noise(int n, int m_xi, mjtNum* nz, long step) {
  if (nz[0] == (mjtNum)step) return;  /* this step's noise is drawn already */
  uint64_t st[4];
  memcpy(st, nz + 1, sizeof(st));
  if (n == 2 && m_xi == 2) {  /* the DIP: the same draws and accumulation, unrolled */
    mjtNum x0 = normal(st), x1 = normal(st);
    memcpy(nz + 1, st, sizeof(st));
    const mjtNum* b = nz + 5;
    for (int i = 0; i < 2; i++) {
      mjtNum y = 0.0;
      int first = 1;
      ACCUMULATE_TERM(y, first, b[2 * i], x0);
      ACCUMULATE_TERM(y, first, b[2 * i + 1], x1);
      nz[9 + i] = y;
    }
    nz[0] = (mjtNum)step;
    return;
  }
  mjtNum xi[MAX_N];
  for (int k = 0; k < m_xi; k++) xi[k] = normal(st);
  memcpy(nz + 1, st, sizeof(st));
  const mjtNum* b = nz + 5;
  mjtNum* f = nz + 5 + n * m_xi;
  for (int i = 0; i < n; i++) f[i] = accumulate(b + i * m_xi, xi, m_xi);  /* apply_matrix */
  nz[0] = (mjtNum)step;
}
#endif

#if NOISE_BUILT
/* the platform's white noise in the block pl = [k_platform, generator (4), then per base
 * joint b: offset_b, s1_b, s2_b, acc_b]: acc_b = xi_b s1_b (the variates drawn once per step
 * number, nb per step, as WhiteNoise.acceleration draws them) and the base force
 * qfrc_applied[dof] = gear (acc_b s2_b) on the joint of actuator act0 + offset_b (act0: the
 * group's first law actuator; an offset keeps every replica on its own base) */
static void platform_noise(const mjModel* m, mjData* d, int nb, mjtNum* pl, int act0,
                           long step) {
  if (pl[0] != (mjtNum)step) {
    uint64_t st[4];
    memcpy(st, pl + 1, sizeof(st));
    for (int b = 0; b < nb; b++) {
      mjtNum* e = pl + 5 + 4 * b;
      e[3] = normal(st) * e[1];
    }
    memcpy(pl + 1, st, sizeof(st));
    pl[0] = (mjtNum)step;
  }
  for (int b = 0; b < nb; b++) {
    const mjtNum* e = pl + 5 + 4 * b;
    int a = act0 + (int)e[0];
    if (a < 0 || a >= m->nu || m->actuator_trntype[a] != mjTRN_JOINT) continue;
    int dof = m->jnt_dofadr[m->actuator_trnid[2 * a]];
    d->qfrc_applied[dof] = m->actuator_gear[6 * a] * (e[3] * e[2]);
  }
}
#endif

static void compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  const Instance* p = (const Instance*)d->plugin_data[instance];
  if (!p) return;
  int sensor = capability_bit & mjPLUGIN_SENSOR;
  if (!(capability_bit & (mjPLUGIN_ACTUATOR | mjPLUGIN_SENSOR)) ||
      (sensor && !p->applied)) {
    return;
  }
  int n = p->n, np = n_params(p->law, n);
  int size = group_size(p->law, n, p->slots, p->noise, p->platform);
  if (p->applied && !sensor) {  /* actuation enabled in applied mode: the forces are in
                                 * qfrc_applied (ctrl included) */
    for (int i = 0; i < n * p->groups; i++) d->actuator_force[p->act[i]] = 0.0;
    return;
  }
  long step = lround(d->time / m->opt.timestep);
  int noise_at = n + 1 + np + delay_size(n, p->slots);
  int platform_at = noise_at + noise_size(n, p->noise);
  (void)noise_at;
  (void)platform_at;
  mjtNum* state = d->plugin_state + m->plugin_stateadr[instance];
  long last_hold = 0;  /* the groups' holds are usually all the same: one division */
  int due = 0;
  for (int g = 0; g < p->groups; g++, state += size) {
    long hold = (long)state[n];
    if (hold != last_hold || g == 0) {
      last_hold = hold;
      due = hold <= 1 || step % hold == 0;
    }
    if (due) {
      if (p->slots > 0) {
        delayed_update(p, g, m, d, state + n + 1, state + n + 1 + np, step, state);
      } else {
        evaluate(p, g, d, state + n + 1, state);
      }
    }
    const mjtNum* f = NULL;
#if NOISE_BUILT
    if (p->platform > 0) {
      platform_noise(m, d, p->platform, state + platform_at, p->act[g * n], step);
    }
    if (p->noise > 0) {
      draw_noise(n, p->noise, state + noise_at, step);
      f = state + noise_at + 5 + n * p->noise;
    }
#endif
    const int* act = p->act + g * n;
    const int* dadr = p->dadr + g * n;
    for (int i = 0; i < n; i++) {
      int a = act[i];
      mjtNum u = f ? state[i] + f[i] : state[i];
      mjtNum force = d->ctrl[m->actuator_ctrladr[a]] + u;
      if (p->applied) {
        d->qfrc_applied[dadr[i]] = m->actuator_gear[6 * a] * force;
      } else {
        d->actuator_force[a] = force;
      }
    }
  }
}

/* for the tests: whether the ziggurat's fast path runs inline (1) or numpy's function draws
 * every variate (0; also in a build without noise) */
int posture_mj_feedback_fast_normal(void) {
#if NOISE_BUILT
  return zig_ready;
#else
  return 0;
#endif
}

/* a sensor on the instance has no outputs (the plugin is a sensor only to run in that stage) */
static int nsensordata(const mjModel* m, int instance, int sensor_id) {
  (void)m;
  (void)instance;
  (void)sensor_id;
  return 0;
}

mjPLUGIN_LIB_INIT(posture_mj_feedback) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_ACTUATOR | mjPLUGIN_SENSOR;
  plugin.needstage = mjSTAGE_POS; /* applied mode: before the velocity stage, no extras */
  plugin.nsensordata = nsensordata;
  plugin.nattribute = (int)(sizeof(kAttributes) / sizeof(kAttributes[0]));
  plugin.attributes = kAttributes;
  plugin.nstate = nstate;
  plugin.init = init;
  plugin.destroy = destroy;
  plugin.copy = copy;
  plugin.reset = reset;
  plugin.compute = compute;
#if NOISE_BUILT
  zig_probe();
#endif
  mjp_registerPlugin(&plugin);
}
