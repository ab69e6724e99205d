/* sources.c: the track-profile sources of plate3dof.profiles in C (see sources.h).
 *
 * Each formula is written in the order of operations of its Python original (named at each
 * function), so that the results agree bit for bit where the same libm functions are used and
 * to rounding elsewhere. C11, no global mutable state, no printing.
 */
#include "sources.h"

#include <ctype.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "source_tables.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846   /* the double np.pi is */
#endif
#define TWO_PI (2.0 * M_PI)           /* Python's 2 * np.pi: exact doubling */

/* ---------------------------------------------------------------------------------------- */
/* messages: "parameter NAME = VALUE breaks the rule: RULE", VALUE as Python's repr          */
/* ---------------------------------------------------------------------------------------- */

static int parse_number(const char *b, const char *e, double *out);

/* Python's repr of a float: the shortest %g that reads back, with ".0" on integral values. */
static void repr_double(char *buf, size_t n, double x) {
    if (isnan(x)) { snprintf(buf, n, "nan"); return; }
    if (isinf(x)) { snprintf(buf, n, x > 0 ? "inf" : "-inf"); return; }
    for (int p = 1; p <= 17; p++) {
        snprintf(buf, n, "%.*g", p, x);
        /* the host's locale may print a decimal comma: messages use the point */
        for (char *c = buf; *c; c++) if (*c == ',') *c = '.';
        double back;
        if ((!parse_number(buf, buf + strlen(buf), &back) && back == x) || p == 17) break;
    }
    if (!strpbrk(buf, ".eni")) {
        size_t l = strlen(buf);
        if (l + 2 < n) { buf[l] = '.'; buf[l + 1] = '0'; buf[l + 2] = 0; }
    }
}

static int fail(char *msg, size_t len, const char *name, const char *value, const char *rule) {
    if (msg && len) snprintf(msg, len, "parameter %s = %s breaks the rule: %s", name, value, rule);
    return 1;
}

static int fail_real(char *msg, size_t len, const char *name, double v, const char *rule) {
    char buf[40];
    repr_double(buf, sizeof buf, v);
    return fail(msg, len, name, buf, rule);
}

static int fail_int(char *msg, size_t len, const char *name, long long v, const char *rule) {
    char buf[32];
    snprintf(buf, sizeof buf, "%lld", v);
    return fail(msg, len, name, buf, rule);
}

static int fail_str(char *msg, size_t len, const char *name, const char *v, size_t vlen,
                    const char *rule) {
    char buf[200];
    if (vlen > sizeof buf - 8) vlen = sizeof buf - 8;
    snprintf(buf, sizeof buf, "'%.*s'%s", (int)vlen, v, vlen == sizeof buf - 8 ? "..." : "");
    return fail(msg, len, name, buf, rule);
}

/* variables.check_value: every real parameter, before any profile rule */
static int check_finite(const char *name, double v, char *msg, size_t len) {
    if (isfinite(v)) return 0;
    return fail_real(msg, len, name, v, "must be finite");
}

/* base.finite / base.positive: the numbers inside the obstacle text, which no variable types */
static int check_finite_field(const char *name, double v, char *msg, size_t len) {
    char rule[96];
    if (isfinite(v)) return 0;
    snprintf(rule, sizeof rule, "%s must be finite", name);
    return fail_real(msg, len, name, v, rule);
}

static int check_positive(const char *name, double v, char *msg, size_t len) {
    char rule[96];
    if (check_finite_field(name, v, msg, len)) return 1;
    if (v > 0) return 0;
    snprintf(rule, sizeof rule, "%s > 0", name);
    return fail_real(msg, len, name, v, rule);
}

/* rule text: head followed by the names joined with ", " (Python's ', '.join) */
static void names_rule(char *rule, size_t n, const char *head, const char *const *names, int count) {
    int o = snprintf(rule, n, "%s", head);
    for (int i = 0; i < count && o > 0 && (size_t)o < n; i++)
        o += snprintf(rule + o, n - (size_t)o, "%s%s", i ? ", " : "", names[i]);
}

/* ---------------------------------------------------------------------------------------- */
/* memory                                                                                    */
/* ---------------------------------------------------------------------------------------- */

static void *default_allocate(void *env, size_t n, size_t size) { (void)env; return calloc(n, size); }
static void default_release(void *env, void *p) { (void)env; free(p); }

static SourceAllocator allocator_or_default(const SourceAllocator *al) {
    SourceAllocator d = {default_allocate, default_release, NULL};
    return (al && al->allocate && al->release) ? *al : d;
}

void source_free(Source *s) {
    if (!s) return;
    if (s->block && s->allocator.release) s->allocator.release(s->allocator.env, s->block);
    memset(s, 0, sizeof *s);
}

/* One zeroed block for n_obst obstacles followed by n_doubles doubles. */
static int take_block(Source *s, size_t n_obst, size_t n_doubles, char *msg, size_t len) {
    size_t bytes = n_obst * sizeof(SourceObstacle) + n_doubles * sizeof(double);
    s->block = bytes ? s->allocator.allocate(s->allocator.env, bytes, 1) : NULL;
    if (bytes && !s->block) {
        if (msg && len) snprintf(msg, len, "out of memory: the source needs %zu bytes", bytes);
        return 1;
    }
    s->obstacles = n_obst ? (SourceObstacle *)s->block : NULL;
    return 0;
}

static double *doubles(const Source *s, size_t n_obst) {
    return (double *)((char *)s->block + n_obst * sizeof(SourceObstacle));
}

/* ---------------------------------------------------------------------------------------- */
/* numbers in text, as Python's float() reads them, whatever the C locale                    */
/* ---------------------------------------------------------------------------------------- */

static int is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }

static void strip(const char **b, const char **e) {
    while (*b < *e && is_space(**b)) (*b)++;
    while (*e > *b && is_space((*e)[-1])) (*e)--;
}

static int ieq(const char *b, size_t n, const char *word) {
    if (strlen(word) != n) return 0;
    for (size_t i = 0; i < n; i++)
        if (tolower((unsigned char)b[i]) != word[i]) return 0;
    return 1;
}

/* Python float() of [b, e): decimal or inf/infinity/nan, surrounding whitespace allowed (no
 * underscores, no hex). strtod does the conversion (correctly rounded) after the decimal
 * point is swapped for the locale's, since a host may have set a locale with a comma. */
static int parse_number(const char *b, const char *e, double *out) {
    char buf[512];
    strip(&b, &e);
    size_t n = (size_t)(e - b);
    if (n == 0 || n >= sizeof buf) return 1;
    const char *p = b;
    if (*p == '+' || *p == '-') p++;
    size_t rest = (size_t)(e - p);
    if (ieq(p, rest, "inf") || ieq(p, rest, "infinity")) { *out = (*b == '-') ? -INFINITY : INFINITY; return 0; }
    if (ieq(p, rest, "nan")) { *out = NAN; return 0; }
    int digits = 0;
    while (p < e && isdigit((unsigned char)*p)) { p++; digits++; }
    if (p < e && *p == '.') { p++; while (p < e && isdigit((unsigned char)*p)) { p++; digits++; } }
    if (!digits) return 1;
    if (p < e && (*p == 'e' || *p == 'E')) {
        p++;
        if (p < e && (*p == '+' || *p == '-')) p++;
        if (p >= e || !isdigit((unsigned char)*p)) return 1;
        while (p < e && isdigit((unsigned char)*p)) p++;
    }
    if (p != e) return 1;
    const char *point = localeconv()->decimal_point;
    char dp = (point && point[0] && !point[1]) ? point[0] : '.';
    memcpy(buf, b, n);
    buf[n] = 0;
    for (size_t i = 0; i < n; i++) if (buf[i] == '.') buf[i] = dp;
    char *end = NULL;
    *out = strtod(buf, &end);
    return (end != buf + n);
}

/* ---------------------------------------------------------------------------------------- */
/* the vehicle (base.Vehicle) and the support positions                                      */
/* ---------------------------------------------------------------------------------------- */

static const char *const LX_NAME[4] = {"lx1", "lx2", "lx3", "lx4"};
static const char *const LY_NAME[4] = {"ly1", "ly2", "ly3", "ly4"};
static const double FRONT_REAR_SIGN[4] = {1.0, -1.0, -1.0, 1.0};   /* base.FRONT_REAR_SIGN */
static const int SIDE_OF_SUPPORT[4] = {0, 0, 1, 1};                /* base.SIDE_OF_SUPPORT */

static int set_vehicle(Source *s, const SourceVehicle *veh, char *msg, size_t len) {
    if (check_finite("v", veh->v, msg, len)) return 1;
    if (veh->v < 0) return fail_real(msg, len, "v", veh->v, "v >= 0 (the vehicle drives forward, towards +X)");
    for (int j = 0; j < 4; j++) if (check_positive(LX_NAME[j], veh->lx[j], msg, len)) return 1;
    for (int j = 0; j < 4; j++) if (check_positive(LY_NAME[j], veh->ly[j], msg, len)) return 1;
    if (check_finite("s0", veh->s0, msg, len)) return 1;
    s->vehicle = *veh;
    for (int j = 0; j < 4; j++) s->X[j] = FRONT_REAR_SIGN[j] * veh->lx[j];
    return 0;
}

/* Vehicle.track_width: float(sum(ly)) / 2.0 */
static double track_width(const SourceVehicle *veh) {
    return (((veh->ly[0] + veh->ly[1]) + veh->ly[2]) + veh->ly[3]) / 2.0;
}

/* base.reached: x >= at - EVENT_RTOL max(1, |at|) */
static int reached(double x, double at) {
    return x >= at - SOURCE_EVENT_RTOL * fmax(1.0, fabs(at));
}

/* ---------------------------------------------------------------------------------------- */
/* heaviside.py                                                                              */
/* ---------------------------------------------------------------------------------------- */

static int make_heaviside(Source *s, int64_t case_index, const double mask[4], double amplitude,
                          double t_step, char *msg, size_t len) {
    static const char *const MASK_NAME[4] = {"mask1", "mask2", "mask3", "mask4"};
    if (case_index == -1) {
        for (int j = 0; j < 4; j++) {
            if (check_finite(MASK_NAME[j], mask[j], msg, len)) return 1;
            s->mask[j] = mask[j];
        }
    } else if (case_index >= 0 && case_index < HEAVISIDE_N_CASES) {
        for (int j = 0; j < 4; j++) s->mask[j] = HEAVISIDE_CASE_MASK[case_index][j];
    } else {
        char rule[160], head[64];
        snprintf(head, sizeof head, "case is -1 (free mask) or 0..%d for ", HEAVISIDE_N_CASES - 1);
        names_rule(rule, sizeof rule, head, HEAVISIDE_CASE_NAME, HEAVISIDE_N_CASES);
        return fail_int(msg, len, "case", (long long)case_index, rule);
    }
    if (check_finite("amplitude", amplitude, msg, len)) return 1;
    if (check_finite("t_step", t_step, msg, len)) return 1;
    s->amplitude = amplitude;
    s->t_step = t_step;
    return 0;
}

/* ---------------------------------------------------------------------------------------- */
/* obstacles.py: parse_obstacles and Obstacle.z / dz                                         */
/* ---------------------------------------------------------------------------------------- */

static size_t count_items(const char *text) {
    size_t n = 1;
    for (const char *c = text; *c; c++) n += (*c == ';');
    return n;
}

/* One item "kind(key=value, ...)" of [b, e) into *o (parse_obstacles and Obstacle.__post_init__). */
static int parse_item(const char *b, const char *e, SourceObstacle *o, char *msg, size_t len) {
    const char *ib = b, *ie = e;
    char rule[256];
    strip(&ib, &ie);
    const char *w = ib;
    while (w < ie && (isalnum((unsigned char)*w) || *w == '_')) w++;
    const char *kw_end = w;
    while (w < ie && is_space(*w)) w++;
    /* _ITEM: ^\s*(\w+)\s*\((.*)\)\s*$, '.' not matching a newline */
    int ok = kw_end > ib && w < ie && *w == '(' && ie - w >= 2 && ie[-1] == ')';
    for (const char *c = w; ok && c < ie; c++) if (*c == '\n') ok = 0;
    if (!ok) return fail_str(msg, len, "obstacles", b, (size_t)(e - b), "each obstacle reads kind(key=value, ...)");
    int kind = -1;
    for (int k = 0; k < N_OBSTACLE_KINDS; k++) if (ieq(ib, (size_t)(kw_end - ib), OBSTACLE_NAME[k])) kind = k;
    if (kind < 0) { names_rule(rule, sizeof rule, "obstacle kind is one of ", OBSTACLE_NAME, N_OBSTACLE_KINDS); return fail_str(msg, len, "obstacles", b, (size_t)(e - b), rule); }
    const int fields = OBSTACLE_FIELDS[kind];
    double x = 0, height = 0, depth = 0, length = 0;
    int have_x = 0, have_h = 0, have_d = 0, have_l = 0, side = 2;   /* side: both */
    const char *p = w + 1, *end = ie - 1;
    while (p <= end) {
        const char *q = p;
        while (q < end && *q != ',') q++;
        const char *fb = p, *fe = q;
        strip(&fb, &fe);
        p = q + 1;
        if (fb == fe) { if (q >= end) break; continue; }
        const char *eq = memchr(fb, '=', (size_t)(fe - fb));
        if (!eq) {
            snprintf(rule, sizeof rule, "'%.*s' is not key=value", (int)(fe - fb), fb);
            return fail_str(msg, len, "obstacles", b, (size_t)(e - b), rule);
        }
        const char *kb = fb, *ke = eq, *vb = eq + 1, *ve = fe;
        strip(&kb, &ke);
        strip(&vb, &ve);
        size_t kl = (size_t)(ke - kb);
        int which = (kl == 1 && *kb == 'x') ? 0
                  : (kl == 6 && !memcmp(kb, "height", 6) && (fields & FIELD_HEIGHT)) ? 1
                  : (kl == 5 && !memcmp(kb, "depth", 5) && (fields & FIELD_DEPTH)) ? 2
                  : (kl == 6 && !memcmp(kb, "length", 6) && (fields & FIELD_LENGTH)) ? 3
                  : (kl == 4 && !memcmp(kb, "side", 4)) ? 4 : -1;
        if (which < 0) {
            snprintf(rule, sizeof rule, "%s takes fields x%s%s%s and side (optional); unknown '%.*s'",
                     OBSTACLE_NAME[kind], fields & FIELD_HEIGHT ? ", height" : "",
                     fields & FIELD_DEPTH ? ", depth" : "", fields & FIELD_LENGTH ? ", length" : "",
                     (int)kl, kb);
            return fail_str(msg, len, "obstacles", b, (size_t)(e - b), rule);
        }
        if (which == 4) {
            side = -1;
            for (int k = 0; k < 3; k++) if (ieq(vb, (size_t)(ve - vb), SIDE_NAME[k])) side = k;
            if (side < 0)
                return fail_str(msg, len, "obstacles", vb, (size_t)(ve - vb), "side is one of left, right, both");
            continue;
        }
        double v;
        if (parse_number(vb, ve, &v))
            return fail_str(msg, len, "obstacles", b, (size_t)(e - b), "x, height, depth and length are numbers");
        if (which == 0) { x = v; have_x = 1; }
        else if (which == 1) { height = v; have_h = 1; }
        else if (which == 2) { depth = v; have_d = 1; }
        else { length = v; have_l = 1; }
    }
    if (!have_x || ((fields & FIELD_HEIGHT) && !have_h) || ((fields & FIELD_DEPTH) && !have_d)
        || ((fields & FIELD_LENGTH) && !have_l)) {
        snprintf(rule, sizeof rule, "%s takes x%s%s%s (side optional): a field is missing",
                 OBSTACLE_NAME[kind], fields & FIELD_HEIGHT ? ", height" : "",
                 fields & FIELD_DEPTH ? ", depth" : "", fields & FIELD_LENGTH ? ", length" : "");
        return fail_str(msg, len, "obstacles", b, (size_t)(e - b), rule);
    }
    o->kind = kind;
    o->x = x;
    o->height = (fields & FIELD_DEPTH) ? depth : height;
    o->length = length;
    o->on[0] = SIDE_ON[side][0];
    o->on[1] = SIDE_ON[side][1];
    if (check_finite_field("x", o->x, msg, len) || check_finite_field("height", o->height, msg, len))
        return 1;
    if (fields & FIELD_LENGTH) {
        char name[32];
        snprintf(name, sizeof name, "%s.length", OBSTACLE_NAME[kind]);
        if (check_positive(name, o->length, msg, len)) return 1;
    }
    return 0;
}

static int make_obstacles(Source *s, const char *text, char *msg, size_t len) {
    if (!text) text = "";
    size_t cap = count_items(text), n = 0;
    if (take_block(s, cap, 0, msg, len)) return 1;
    const char *p = text;
    for (;;) {
        const char *q = strchr(p, ';');
        const char *e = q ? q : p + strlen(p);
        const char *b = p, *ee = e;
        strip(&b, &ee);
        if (b < ee && parse_item(p, e, &s->obstacles[n++], msg, len)) return 1;
        if (!q) break;
        p = q + 1;
    }
    s->n_obstacles = n;
    return 0;
}

/* Obstacle.z, Obstacle.dz and Obstacle.ddz at track distance s (one side's share is summed by
 * the caller). */
static void obstacle_eval(const SourceObstacle *o, double s, double *z, double *dz, double *ddz) {
    const double u = s - o->x, H = o->height, L = o->length;
    const int after_start = reached(u, 0.0);
    const int inside = after_start && !reached(u, L);
    *ddz = 0.0;   /* piecewise linear or flat but the bump */
    switch (o->kind) {
    case OBSTACLE_STEP:
        *z = after_start ? H : 0.0; *dz = 0.0; break;
    case OBSTACLE_RAMP:
        *z = inside ? H * u / L : (after_start ? H : 0.0); *dz = inside ? H / L : 0.0; break;
    case OBSTACLE_WEDGE:
        *z = inside ? H * u / L : 0.0; *dz = inside ? H / L : 0.0; break;
    case OBSTACLE_BUMP:
        *z = inside ? 0.5 * H * (1.0 - cos(TWO_PI * u / L)) : 0.0;
        *dz = inside ? M_PI * H / L * sin(TWO_PI * u / L) : 0.0;
        *ddz = inside ? 2 * (M_PI * M_PI) * H / (L * L) * cos(TWO_PI * u / L) : 0.0;
        break;
    default:   /* pothole */
        *z = inside ? -H : 0.0; *dz = 0.0; break;
    }
}

/* ---------------------------------------------------------------------------------------- */
/* numpy's default_rng(seed): SeedSequence(seed) -> PCG64 -> Generator.uniform                */
/* ---------------------------------------------------------------------------------------- */

typedef struct { uint64_t hi, lo; } U128;

static U128 u128_add(U128 a, U128 b) {
    U128 r;
    r.lo = a.lo + b.lo;
    r.hi = a.hi + b.hi + (r.lo < a.lo);
    return r;
}

static U128 u128_mul(U128 a, U128 b) {   /* a b mod 2^128 */
    const uint64_t a0 = a.lo & 0xffffffffu, a1 = a.lo >> 32, b0 = b.lo & 0xffffffffu, b1 = b.lo >> 32;
    const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    const uint64_t mid = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    U128 r;
    r.lo = (p00 & 0xffffffffu) | (mid << 32);
    r.hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32) + a.hi * b.lo + a.lo * b.hi;
    return r;
}

typedef struct { U128 state, inc; } Pcg64;

static const U128 PCG_MULT = {0x2360ED051FC65DA4ull, 0x4385DF649FCCF645ull};

static void pcg_step(Pcg64 *g) { g->state = u128_add(u128_mul(g->state, PCG_MULT), g->inc); }

static uint64_t pcg_next64(Pcg64 *g) {   /* pcg_setseq_128_xsl_rr_64: step, then output */
    pcg_step(g);
    const uint64_t x = g->state.hi ^ g->state.lo;
    const unsigned rot = (unsigned)(g->state.hi >> 58);
    return (x >> rot) | (x << ((64u - rot) & 63u));
}

/* SeedSequence(seed).generate_state(4, uint64) and pcg64_set_seed */
static void pcg_seed(Pcg64 *g, uint64_t seed) {
    const uint32_t INIT_A = 0x43b0d7e5u, MULT_A = 0x931e8875u, INIT_B = 0x8b51f9ddu,
                   MULT_B = 0x58f38dedu, MIX_L = 0xca01f9ddu, MIX_R = 0x4973f715u;
    uint32_t entropy[2] = {(uint32_t)seed, (uint32_t)(seed >> 32)};
    const int n_entropy = (seed >> 32) ? 2 : 1;   /* the int's 32-bit words, low first; 0 -> [0] */
    uint32_t pool[4], hash_const = INIT_A;
#define HASHMIX(value, out) do { uint32_t v_ = (value) ^ hash_const; hash_const *= MULT_A; \
        v_ *= hash_const; v_ ^= v_ >> 16; (out) = v_; } while (0)
    for (int i = 0; i < 4; i++) HASHMIX(i < n_entropy ? entropy[i] : 0u, pool[i]);
    for (int src = 0; src < 4; src++)
        for (int dst = 0; dst < 4; dst++)
            if (src != dst) {
                uint32_t h, r;
                HASHMIX(pool[src], h);
                r = MIX_L * pool[dst] - MIX_R * h;
                r ^= r >> 16;
                pool[dst] = r;
            }
#undef HASHMIX
    uint32_t words[8];
    uint32_t hb = INIT_B;
    for (int i = 0; i < 8; i++) {
        uint32_t v = pool[i % 4] ^ hb;
        hb *= MULT_B;
        v *= hb;
        v ^= v >> 16;
        words[i] = v;
    }
    uint64_t val[4];
    for (int i = 0; i < 4; i++) val[i] = (uint64_t)words[2 * i] | ((uint64_t)words[2 * i + 1] << 32);
    const U128 initstate = {val[0], val[1]}, initseq = {val[2], val[3]};
    g->state.hi = 0; g->state.lo = 0;
    g->inc.hi = (initseq.hi << 1) | (initseq.lo >> 63);
    g->inc.lo = (initseq.lo << 1) | 1u;
    pcg_step(g);
    g->state = u128_add(g->state, initstate);
    pcg_step(g);
}

/* Generator.uniform: low + (high - low) next_double, next_double = (next64 >> 11) 2^-53 */
static void rng_uniform(Pcg64 *g, double low, double high, size_t n, double *out) {
    const double range = high - low;
    for (size_t i = 0; i < n; i++)
        out[i] = low + range * ((double)(pcg_next64(g) >> 11) * (1.0 / 9007199254740992.0));
}

void source_rng_uniform(uint64_t seed, double low, double high, size_t n, double *out) {
    Pcg64 g;
    pcg_seed(&g, seed);
    rng_uniform(&g, low, high, n, out);
}

/* ---------------------------------------------------------------------------------------- */
/* random_track.py and spectra.py                                                            */
/* ---------------------------------------------------------------------------------------- */

/* random_track.frequencies: checks; n_k = n_min + (k + 1/2) dn */
static int check_band(double n_min, double n_max, int64_t K, char *msg, size_t len) {
    if (check_positive("n_min", n_min, msg, len)) return 1;
    if (check_finite("n_max", n_max, msg, len)) return 1;
    if (!(n_max > n_min)) {
        char rule[64], v[40];
        repr_double(v, sizeof v, n_min);
        snprintf(rule, sizeof rule, "n_max > n_min = %s", v);
        return fail_real(msg, len, "n_max", n_max, rule);
    }
    if (K < 1 || K > SOURCE_MAX_HARMONICS) {
        char rule[64];
        snprintf(rule, sizeof rule, "n_harmonics is an integer in 1..%d", SOURCE_MAX_HARMONICS);
        return fail_int(msg, len, "n_harmonics", (long long)K, rule);
    }
    return 0;
}

static int check_seed(int64_t seed, char *msg, size_t len) {
    return seed < 0 ? fail_int(msg, len, "seed", (long long)seed, "seed is an integer >= 0") : 0;
}

/* The clock of the phasor recurrence: P holds x = s0 + v t at time t; R turns it by one step
 * dt; steps counts the rotations since P was last computed from cos/sin. */
typedef struct SourceClock {
    double t, dt;
    unsigned steps;
    int have_p, have_r;
    int width;   /* the lines kernel: 4 (AVX), 2 (SSE2, NEON) or 1 (plain C) */
} SourceClock;

#define CLOCK_DOUBLES ((sizeof(SourceClock) + sizeof(double) - 1) / sizeof(double))

/* The lines in blocks of four, each block one run of LANE_DOUBLES doubles (struct of arrays
 * per block: one pass reads memory in order): Pr, Pi, Rr, Ri, w, then Dr, Di of supports 1..4,
 * four lines each. A K that is no multiple of 4 is padded with zero lines (zero w, D): they add
 * exact zeros. */
enum { L_PR = 0, L_PI = 4, L_RR = 8, L_RI = 12, L_W = 16, L_D = 20, LANE_DOUBLES = 52 };
#define LANE(s, k, field) ((s)->lanes[((k) / 4) * LANE_DOUBLES + (field) + (k) % 4])

static int lines_kernel_width(void);   /* the widest kernel this CPU runs (below) */


/* The arrays of K lines in one block: n, w, cr[2], ci[2], dcr[2], dci[2], two scratch arrays
 * (amplitudes, phases) = 12 K doubles; then the clock; then for the per-step sums, with K4 = K
 * rounded up to a multiple of 4 (zero lines K.. K4 - 1: zero w, zero D), the K4 / 4 blocks of
 * LANE_DOUBLES, from a 64-byte boundary (a cache line: 8 doubles of slack). */
static int take_lines(Source *s, double n_min, double n_max, size_t K, double **A, double **phi,
                      char *msg, size_t len) {
    const size_t K4 = (K + 3) / 4 * 4;
    if (take_block(s, 0, 12 * K + CLOCK_DOUBLES + K4 / 4 * LANE_DOUBLES + 8, msg, len)) return 1;
    double *d = doubles(s, 0);
    s->K = K;
    s->n = d; s->w = d + K;
    for (int side = 0; side < 2; side++) {
        s->cr[side] = d + (2 + side) * K;
        s->ci[side] = d + (4 + side) * K;
        s->dcr[side] = d + (6 + side) * K;
        s->dci[side] = d + (8 + side) * K;
    }
    *A = d + 10 * K;
    *phi = d + 11 * K;
    s->clock = (SourceClock *)(d + 12 * K);   /* no phasor yet */
    s->clock->width = lines_kernel_width();
    char *e = (char *)(d + 12 * K + CLOCK_DOUBLES);   /* zeroed by the allocator */
    s->K4 = K4;
    s->lanes = (double *)(e + (64 - (uintptr_t)e % 64) % 64);
    const double dn = (n_max - n_min) / (double)K;
    for (size_t k = 0; k < K; k++) {
        s->n[k] = n_min + ((double)k + 0.5) * dn;
        s->w[k] = TWO_PI * s->n[k];             /* RandomTrack._eval: w = 2 pi n */
    }
    return 0;
}

/* RandomTrack._eval with derivative: i w (cr + i ci) = (0 cr - w ci) + i (0 ci + w cr);
 * then each support's lines D = C e^{i w X_j} (the support's offset along its track folded into
 * the coefficient, so that one phasor e^{i w x} per line serves all four supports) */
static void derivative_lines(Source *s) {
    for (int side = 0; side < 2; side++)
        for (size_t k = 0; k < s->K; k++) {
            s->dcr[side][k] = 0.0 * s->cr[side][k] - s->w[k] * s->ci[side][k];
            s->dci[side][k] = 0.0 * s->ci[side][k] + s->w[k] * s->cr[side][k];
        }
    for (size_t k = 0; k < s->K; k++) {
        for (int j = 0; j < 4; j++) {
            const int side = SIDE_OF_SUPPORT[j];
            const double a = s->w[k] * s->X[j], c = cos(a), sn = sin(a);
            const double cr = s->cr[side][k], ci = s->ci[side][k];
            LANE(s, k, L_D + 8 * j) = cr * c - ci * sn;
            LANE(s, k, L_D + 8 * j + 4) = cr * sn + ci * c;
        }
        LANE(s, k, L_W) = s->w[k];
    }
}

/* C e^{i a}: numpy's complex exp of (0 + i a) is (cos a, sin a), times the real amplitude */
static void polar(double A, double a, double *re, double *im) {
    *re = A * cos(a);
    *im = A * sin(a);
}

static double alternating(size_t k) { return (k % 2 == 0) ? 1.0 : -1.0; }

static int make_iso8608(Source *s, const char *road_class, int64_t seed, double n_min,
                        double n_max, int64_t K, double waviness, double decay, char *msg, size_t len) {
    if (check_finite("waviness", waviness, msg, len)) return 1;
    if (check_finite("coherence_decay", decay, msg, len)) return 1;
    if (decay < 0) return fail_real(msg, len, "coherence_decay", decay, "coherence_decay >= 0");
    if (check_band(n_min, n_max, K, msg, len)) return 1;
    /* spectra.iso_class_gd0: str(road_class).strip().upper() */
    const char *b = road_class ? road_class : "", *e = b + strlen(b);
    strip(&b, &e);
    int cls = -1;
    for (int c = 0; c < ISO_N_CLASSES; c++)
        if ((size_t)(e - b) == strlen(ISO_CLASS_NAME[c]) && toupper((unsigned char)*b) == ISO_CLASS_NAME[c][0]) cls = c;
    if (cls < 0) {
        char rule[64];
        names_rule(rule, sizeof rule, "road_class is one of ", ISO_CLASS_NAME, ISO_N_CLASSES);
        return fail_str(msg, len, "road_class", road_class ? road_class : "", road_class ? strlen(road_class) : 0, rule);
    }
    if (check_seed(seed, msg, len)) return 1;
    double *A, *phi;
    if (take_lines(s, n_min, n_max, (size_t)K, &A, &phi, msg, len)) return 1;
    const double dn = (n_max - n_min) / (double)K, gd0 = ISO_GD0[cls], B = track_width(&s->vehicle);
    for (size_t k = 0; k < (size_t)K; k++) {
        const double G = gd0 * pow(s->n[k] / ISO_N0, -waviness);   /* iso8608_psd */
        A[k] = sqrt(2.0 * G * dn);                                  /* amplitudes */
    }
    Pcg64 g;
    pcg_seed(&g, (uint64_t)seed);
    rng_uniform(&g, 0.0, TWO_PI, (size_t)K, phi);
    for (size_t k = 0; k < (size_t)K; k++) {
        const double gamma = exp(-decay * s->n[k] * B);             /* exponential_coherence */
        polar(A[k], phi[k], &s->cr[0][k], &s->ci[0][k]);
        polar(A[k], phi[k] + alternating(k) * acos(gamma), &s->cr[1][k], &s->ci[1][k]);
    }
    derivative_lines(s);
    return 0;
}

/* spectra.rail_psd: per_cycle(S)(n) = 2 pi S(2 pi n), S in m^2/(rad/m) */
static void rail_psd(int spectrum, double n, double *Gv, double *Gc) {
    const double W = TWO_PI * n, W2 = W * W;   /* np.asarray(Omega) ** 2 is a square */
    double Sv, Sc;
    if (spectrum < FRA_N_CLASSES) {            /* fra_vertical, fra_crosslevel (cm2_to_m2) */
        const double Av = FRA_AV[spectrum];
        Sv = FRA_K * Av * FRA_OMEGA_C2 / (W2 * (W2 + FRA_OMEGA_C2)) * CM2_IN_M2;
        Sc = 4 * FRA_K * Av * FRA_OMEGA_C2 / ((W2 + FRA_OMEGA_C2) * (W2 + FRA_OMEGA_S2[spectrum])) * CM2_IN_M2;
    } else {                                   /* german_vertical, german_crosslevel */
        const double Av = (spectrum == FRA_N_CLASSES) ? DE_AV_LOW : DE_AV_HIGH;
        Sv = Av * DE_OMEGA_C2 / ((W2 + DE_OMEGA_R2) * (W2 + DE_OMEGA_C2));
        Sc = DE_2B_2 * (Av / DE_B2 * DE_OMEGA_C2 * W2
                        / ((W2 + DE_OMEGA_R2) * (W2 + DE_OMEGA_C2) * (W2 + DE_OMEGA_S2)));
    }
    *Gv = TWO_PI * Sv;
    *Gc = TWO_PI * Sc;
}

static int make_rail(Source *s, const char *spectrum, int64_t seed, double n_min, double n_max,
                     int64_t K, char *msg, size_t len) {
    /* rail_psd: str(spectrum).strip().upper().replace("-", "_") */
    char key[32];
    const char *b = spectrum ? spectrum : "", *e = b + strlen(b);
    strip(&b, &e);
    int sp = -1;
    if ((size_t)(e - b) < sizeof key) {
        size_t n = (size_t)(e - b);
        for (size_t i = 0; i < n; i++) key[i] = b[i] == '-' ? '_' : (char)toupper((unsigned char)b[i]);
        key[n] = 0;
        for (int i = 0; i < RAIL_N_SPECTRA; i++) if (!strcmp(key, RAIL_SPECTRUM_NAME[i])) sp = i;
    }
    if (sp < 0) {
        char rule[160];
        names_rule(rule, sizeof rule, "spectrum is one of ", RAIL_SPECTRUM_NAME, RAIL_N_SPECTRA);
        return fail_str(msg, len, "spectrum", spectrum ? spectrum : "", spectrum ? strlen(spectrum) : 0, rule);
    }
    if (check_band(n_min, n_max, K, msg, len)) return 1;
    if (check_seed(seed, msg, len)) return 1;
    double *A, *phi;   /* A: scratch the ISO road uses, unused here */
    if (take_lines(s, n_min, n_max, (size_t)K, &A, &phi, msg, len)) return 1;
    const double dn = (n_max - n_min) / (double)K;
    Pcg64 g;
    pcg_seed(&g, (uint64_t)seed);
    rng_uniform(&g, 0.0, TWO_PI, (size_t)K, phi);
    for (size_t k = 0; k < (size_t)K; k++) {
        double Gv, Gc, vr, vi, cr, ci;
        rail_psd(sp, s->n[k], &Gv, &Gc);
        polar(sqrt(2.0 * Gv * dn), phi[k], &vr, &vi);
        polar(sqrt(2.0 * Gc * dn), phi[k] + alternating(k) * M_PI / 2, &cr, &ci);
        /* Cc / 2 is numpy's complex division by (2 + 0i): exact halves */
        s->cr[0][k] = vr + cr * 0.5; s->ci[0][k] = vi + ci * 0.5;
        s->cr[1][k] = vr - cr * 0.5; s->ci[1][k] = vi - ci * 0.5;
    }
    (void)A;
    derivative_lines(s);
    return 0;
}

/* ---------------------------------------------------------------------------------------- */
/* measured.py: the table and scipy's PchipInterpolator                                      */
/* ---------------------------------------------------------------------------------------- */

static double sign(double x) { return (x > 0) - (x < 0); }   /* np.sign, finite x */

/* PchipInterpolator._edge_case */
static double pchip_edge(double h0, double h1, double m0, double m1) {
    double d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1);
    const int mask = sign(d) != sign(m0);
    const int mask2 = (sign(m0) != sign(m1)) && (fabs(d) > 3. * fabs(m0));
    if (mask) d = 0.;
    else if (mask2) d = 3. * m0;
    return d;
}

/* PchipInterpolator._find_derivatives, then CubicHermiteSpline's coefficients and
 * PPoly.derivative's (rising factorials 3, 2, 1). dk, hk, mk: scratch of N. */
static void pchip_build(const double *x, const double *y, size_t N, double *dk, double *hk,
                        double *mk, double *c[4], double *dc[3]) {
    for (size_t i = 0; i + 1 < N; i++) {
        hk[i] = x[i + 1] - x[i];
        mk[i] = (y[i + 1] - y[i]) / hk[i];
    }
    if (N == 2) {
        dk[0] = dk[1] = mk[0];
    } else {
        for (size_t i = 1; i + 1 < N; i++) {
            const int condition = (sign(mk[i]) != sign(mk[i - 1])) || (mk[i] == 0) || (mk[i - 1] == 0);
            if (condition) { dk[i] = 0.0; continue; }
            const double w1 = 2 * hk[i] + hk[i - 1], w2 = hk[i] + 2 * hk[i - 1];
            const double whmean = (w1 / mk[i - 1] + w2 / mk[i]) / (w1 + w2);
            dk[i] = 1.0 / whmean;
        }
        dk[0] = pchip_edge(hk[0], hk[1], mk[0], mk[1]);
        dk[N - 1] = pchip_edge(hk[N - 2], hk[N - 3], mk[N - 2], mk[N - 3]);
    }
    for (size_t i = 0; i + 1 < N; i++) {
        const double dx = hk[i], slope = mk[i];   /* np.diff(y) / dx: the same numbers */
        const double t = (dk[i] + dk[i + 1] - 2 * slope) / dx;
        c[0][i] = t / dx;
        c[1][i] = (slope - dk[i]) / dx - t;
        c[2][i] = dk[i];
        c[3][i] = y[i];
        dc[0][i] = c[0][i] * 3.0;
        dc[1][i] = c[1][i] * 2.0;
        dc[2][i] = c[2][i] * 1.0;
    }
}

/* _ppoly.find_interval_ascending for xval in [x[0], x[N-1]]: x[i] <= xval < x[i+1], the last
 * interval closed on the right. */
static size_t find_interval(const double *x, size_t N, double xval) {
    if (xval >= x[N - 1]) return N - 2;
    size_t low = 0, high = N - 2;
    while (low < high) {
        const size_t mid = (low + high) / 2;
        if (xval < x[mid]) high = mid;
        else if (xval >= x[mid + 1]) low = mid + 1;
        else { low = mid; break; }
    }
    return low;
}

/* _ppoly.evaluate_poly1: sum c[k-1-kp] z with z = 1, s, s s, s s s (lowest order first) */
static double poly_eval(double const *const *c, int k, size_t i, double s) {
    double res = 0.0, z = 1.0;
    for (int kp = 0; kp < k; kp++) {
        res = res + c[k - kp - 1][i] * z * 1.0;
        if (kp < k - 1) z *= s;
    }
    return res;
}

static int make_table(Source *s, const double *table, size_t rows, char *msg, size_t len) {
    if (rows < 2) {
        char v[48];
        snprintf(v, sizeof v, "(%zu, 3)", rows);
        return fail(msg, len, "file", v, "the table has at least two rows of distance,left,right");
    }
    for (size_t i = 0; i < 3 * rows; i++)
        if (!isfinite(table[i])) return fail(msg, len, "file", "'non-finite entry'", "all table entries are finite");
    for (size_t i = 0; i + 1 < rows; i++)
        if (!(table[3 * (i + 1)] - table[3 * i] > 0))
            return fail(msg, len, "file", "'distance column'", "distance is strictly increasing");
    /* xs (N), per track y (N), c0..c3 and dc0..dc2 (N-1 each, N allotted), scratch dk hk mk */
    const size_t N = rows;
    if (take_block(s, 0, N * (1 + 2 * (1 + 7)) + 3 * N, msg, len)) return 1;
    double *d = doubles(s, 0), *y[2];
    s->N = N;
    s->xs = d; d += N;
    for (int side = 0; side < 2; side++) {
        y[side] = d; d += N;
        for (int k = 0; k < 4; k++) { s->pc[side][k] = d; d += N; }
        for (int k = 0; k < 3; k++) { s->pd[side][k] = d; d += N; }
    }
    double *dk = d, *hk = d + N, *mk = d + 2 * N;
    for (size_t i = 0; i < N; i++) {
        s->xs[i] = table[3 * i];
        y[0][i] = table[3 * i + 1];
        y[1][i] = table[3 * i + 2];
    }
    for (int side = 0; side < 2; side++) pchip_build(s->xs, y[side], N, dk, hk, mk, s->pc[side], s->pd[side]);
    return 0;
}

/* measured._header_lines: leading comment/blank lines, plus a first line that is not numbers */
static int all_numbers(const char *b, const char *e) {
    const char *p = b;
    for (;;) {
        const char *q = memchr(p, ',', (size_t)(e - p));
        double v;
        if (parse_number(p, q ? q : e, &v)) return 0;
        if (!q) return 1;
        p = q + 1;
    }
}

/* next line of [*p, end): universal newlines (\n, \r\n, \r) as Python's text mode */
static int next_line(const char **p, const char *end, const char **b, const char **e) {
    if (*p >= end) return 0;
    *b = *p;
    const char *q = *p;
    while (q < end && *q != '\n' && *q != '\r') q++;
    *e = q;
    if (q < end && *q == '\r' && q + 1 < end && q[1] == '\n') q++;
    *p = (q < end) ? q + 1 : end;
    return 1;
}

/* measured.read_table (np.loadtxt(delimiter=",", comments="#", skiprows=header)) */
static int read_csv(Source *s, const char *path, char *msg, size_t len) {
    FILE *f = fopen(path, "rb");
    if (!f) return fail_str(msg, len, "file", path, strlen(path), "the profile table file must exist");
    long size = (fseek(f, 0, SEEK_END) == 0) ? ftell(f) : -1;
    if (size < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return fail_str(msg, len, "file", path, strlen(path), "the profile table file must be readable");
    }
    /* text, then the parsed rows (at most one row per line, 3 doubles) */
    size_t lines = 1;
    char *text = s->allocator.allocate(s->allocator.env, (size_t)size + 1, 1);
    if (!text) { fclose(f); return fail_str(msg, len, "file", path, strlen(path), "out of memory reading the file"); }
    size_t got = fread(text, 1, (size_t)size, f);
    fclose(f);
    text[got] = 0;
    for (size_t i = 0; i < got; i++) lines += (text[i] == '\n' || text[i] == '\r');
    double *rows = s->allocator.allocate(s->allocator.env, 3 * lines, sizeof(double));
    int rc = 0;
    if (!rows) { s->allocator.release(s->allocator.env, text); return fail_str(msg, len, "file", path, strlen(path), "out of memory reading the file"); }
    const char *p = text, *end = text + got, *b, *e;
    size_t skip = 0;
    while (next_line(&p, end, &b, &e)) {
        const char *tb = b, *te = e;
        strip(&tb, &te);
        if (tb == te || *tb == '#') { skip++; continue; }
        if (!all_numbers(tb, te)) skip++;
        break;
    }
    p = text;
    size_t n = 0, line = 0;
    int columns = -1;
    while (next_line(&p, end, &b, &e)) {
        if (line++ < skip) continue;
        const char *hash = memchr(b, '#', (size_t)(e - b));
        if (hash) e = hash;
        const char *tb = b, *te = e;
        strip(&tb, &te);
        if (tb == te) continue;
        int col = 0;
        double v[3] = {0, 0, 0};
        for (const char *q = tb;; col++) {
            const char *c = memchr(q, ',', (size_t)(te - q));
            double x;
            if (parse_number(q, c ? c : te, &x)) { col = -1; break; }
            if (col < 3) v[col] = x;
            if (!c) { col++; break; }
            q = c + 1;
        }
        if (col < 0 || (columns >= 0 && col != columns)) {
            char rule[96];
            snprintf(rule, sizeof rule, "rows are three numbers distance,left,right (line %zu)", line);
            rc = fail_str(msg, len, "file", path, strlen(path), rule);
            break;
        }
        columns = col;
        if (col == 3) { rows[3 * n] = v[0]; rows[3 * n + 1] = v[1]; rows[3 * n + 2] = v[2]; }
        n++;
    }
    if (!rc && columns != 3 && n > 0) {
        char v[48];
        snprintf(v, sizeof v, "(%zu, %d)", n, columns);
        rc = fail(msg, len, "file", v, "the table has at least two rows of distance,left,right");
    }
    s->allocator.release(s->allocator.env, text);
    if (!rc) rc = make_table(s, rows, n, msg, len);
    s->allocator.release(s->allocator.env, rows);
    return rc;
}

/* MeasuredTrack.z / dz / ddz on one side at distance s: clamped into the table, dz and ddz 0
 * outside it; ddz = 6 c0 u + 2 c1 (the PCHIP's second derivative, scipy's derivative(2)) */
static void table_eval(const Source *s, int side, double x, double *z, double *dz, double *ddz) {
    const double a = s->xs[0], b = s->xs[s->N - 1];
    const double xc = x < a ? a : (x > b ? b : x);
    const size_t i = find_interval(s->xs, s->N, xc);
    const double u = xc - s->xs[i];
    *z = poly_eval((double const *const *)s->pc[side], 4, i, u);
    *dz = (x < a || x > b) ? 0.0 : poly_eval((double const *const *)s->pd[side], 3, i, u);
    *ddz = (x < a || x > b) ? 0.0
           : (2.0 * s->pc[side][1][i]) * 1.0 + ((3.0 * 2.0) * s->pc[side][0][i]) * u * 1.0;
}

/* ---------------------------------------------------------------------------------------- */
/* making and evaluating                                                                     */
/* ---------------------------------------------------------------------------------------- */

size_t source_sizeof(void) { return sizeof(Source); }

#define VEHICLE_OF(P, vals) { (vals)[P##_v].real, (vals)[P##_s0].real, \
    {(vals)[P##_lx1].real, (vals)[P##_lx2].real, (vals)[P##_lx3].real, (vals)[P##_lx4].real}, \
    {(vals)[P##_ly1].real, (vals)[P##_ly2].real, (vals)[P##_ly3].real, (vals)[P##_ly4].real}}

static const size_t N_PAR_OF[] = {0, HEAVISIDE_N_PAR, OBSTACLES_N_PAR, HARMONIC_N_PAR,
                                  ISO8608_N_PAR, RAIL_N_PAR, CSV_N_PAR};

int source_make(Source *s, SourceKind kind, const SourceValue *v, size_t n_values,
                const char *resources, const SourceAllocator *al, char *msg, size_t len) {
    int rc;
    if (msg && len) msg[0] = 0;
    source_free(s);
    s->allocator = allocator_or_default(al);
    if (kind <= SOURCE_NONE || kind > SOURCE_CSV || n_values != N_PAR_OF[kind]) {
        if (msg && len) snprintf(msg, len, "source kind %d with %zu parameter values: unknown kind or wrong count",
                                 (int)kind, n_values);
        rc = 1;
    } else if (kind == SOURCE_HEAVISIDE) {
        const double mask[4] = {v[HEAVISIDE_mask1].real, v[HEAVISIDE_mask2].real,
                                v[HEAVISIDE_mask3].real, v[HEAVISIDE_mask4].real};
        rc = make_heaviside(s, v[HEAVISIDE_case].integer, mask, v[HEAVISIDE_amplitude].real,
                            v[HEAVISIDE_t_step].real, msg, len);
    } else if (kind == SOURCE_OBSTACLES) {
        const SourceVehicle veh = VEHICLE_OF(OBSTACLES, v);
        rc = set_vehicle(s, &veh, msg, len) || make_obstacles(s, v[OBSTACLES_obstacles].string, msg, len);
    } else if (kind == SOURCE_HARMONIC) {
        const SourceVehicle veh = VEHICLE_OF(HARMONIC, v);
        static const char *const NAMES[3][2] = {{"wavelength_left", "wavelength_right"},
                                                {"amplitude_left", "amplitude_right"},
                                                {"phase_left", "phase_right"}};
        const double vals[3][2] = {{v[HARMONIC_wavelength_left].real, v[HARMONIC_wavelength_right].real},
                                   {v[HARMONIC_amplitude_left].real, v[HARMONIC_amplitude_right].real},
                                   {v[HARMONIC_phase_left].real, v[HARMONIC_phase_right].real}};
        rc = set_vehicle(s, &veh, msg, len);
        for (int i = 0; i < 2 && !rc; i++)   /* HarmonicTrack.__post_init__ order */
            rc = check_positive(NAMES[0][i], vals[0][i], msg, len) || check_finite(NAMES[1][i], vals[1][i], msg, len)
                 || check_finite(NAMES[2][i], vals[2][i], msg, len);
        for (int i = 0; i < 2 && !rc; i++) {
            s->wavelength[i] = vals[0][i];
            s->track_amplitude[i] = vals[1][i];
            s->phase[i] = vals[2][i];
        }
    } else if (kind == SOURCE_ISO8608) {
        const SourceVehicle veh = VEHICLE_OF(ISO8608, v);
        rc = set_vehicle(s, &veh, msg, len)
             || make_iso8608(s, v[ISO8608_road_class].string, v[ISO8608_seed].integer,
                             v[ISO8608_n_min].real, v[ISO8608_n_max].real, v[ISO8608_n_harmonics].integer,
                             v[ISO8608_waviness].real, v[ISO8608_coherence_decay].real, msg, len);
    } else if (kind == SOURCE_RAIL) {
        const SourceVehicle veh = VEHICLE_OF(RAIL, v);
        rc = set_vehicle(s, &veh, msg, len)
             || make_rail(s, v[RAIL_spectrum].string, v[RAIL_seed].integer, v[RAIL_n_min].real,
                          v[RAIL_n_max].real, v[RAIL_n_harmonics].integer, msg, len);
    } else {
        const SourceVehicle veh = VEHICLE_OF(CSV, v);
        const char *file = v[CSV_file].string ? v[CSV_file].string : "";
        rc = set_vehicle(s, &veh, msg, len);
        if (!rc && file[0]) {
            rc = read_csv(s, file, msg, len);
        } else if (!rc) {   /* tables._csv_path: the copy in the FMU's resources */
            char path[4096];
            if (!resources || !resources[0]
                || (size_t)snprintf(path, sizeof path, "%s/%s", resources, SOURCE_EXAMPLE_CSV) >= sizeof path)
                rc = fail(msg, len, "file", "''", "an empty file names the example table in the FMU's "
                          "resources folder, which the host did not give");
            else
                rc = read_csv(s, path, msg, len);
        }
    }
    if (rc) {
        SourceAllocator keep = s->allocator;
        source_free(s);
        s->allocator = keep;
        return 1;
    }
    s->kind = kind;
    return 0;
}

/* Random tracks per step. Each support's track is z_j(x) = Re sum_k D_jk P_k with
 * P_k = e^{i w_k x}, x = s0 + v t (RandomTrack._eval's sum with the support's offset in D),
 * z_j' = -sum_k w_k Im(D_jk P_k). At a constant step the phasors turn by R_k = e^{i w_k v dt}:
 * one complex product per line instead of a cos and a sin per line and support. A time that
 * differs from t + dt in its last bits (t accumulated by the host) turns P by the difference
 * too, to first order (exact to (w v dt 1e-9)^2). P is recomputed from cos/sin every
 * REANCHOR_STEPS steps, so rounding in the products cannot build up beyond a few ulps, and at
 * any other time (the first two calls, a new step size, a jump back after an FMU state was
 * restored). What remains against the direct sum of RandomTrack._eval is that sum's own
 * rounding of the argument s w (docs/native_sources.md). */
#ifndef REANCHOR_STEPS
#define REANCHOR_STEPS 64u
#endif

/* x = s0 + v t as hi + lo, exactly (Dekker's product and Knuth's sum; no fused multiply-add,
 * -ffp-contract=off): the track's position at 3 km is otherwise off by up to half an ulp
 * (2e-13 m), a shift common to every line that shows in dh at 1e-12 of its peak. */
static void split(double a, double *hi, double *lo) {
    const double c = 134217729.0 * a;   /* 2^27 + 1 */
    *hi = c - (c - a);
    *lo = a - *hi;
}

/* the rounding error of p = a b: a b = p + product_error(a, b, p) exactly */
static double product_error(double a, double b, double p) {
    double ah, al, bh, bl;
    split(a, &ah, &al);
    split(b, &bh, &bl);
    return ((ah * bh - p) + ah * bl + al * bh) + al * bl;
}

static void position(double s0, double v, double t, double *hi, double *lo) {
    const double p = v * t, pe = product_error(v, t, p);
    const double x = s0 + p, bb = x - s0, se = (s0 - (x - bb)) + (p - bb);
    *hi = x;
    *lo = se + pe;
}

/* P = e^{i w (hi + lo)} = e^{i a} (1 + i e), a = fl(w hi), e = w lo + (w hi - a): exact to
 * e^2 ~ 1e-23 (the argument's own rounding, up to 4e-12 rad at 3 km, taken out as well) */
static void phasors_at(const Source *s, double t) {
    double hi, lo;
    position(s->vehicle.s0, s->vehicle.v, t, &hi, &lo);
    for (size_t k = 0; k < s->K; k++) {
        const double a = s->w[k] * hi, c = cos(a), sn = sin(a);
        const double e = s->w[k] * lo + product_error(s->w[k], hi, a);
        LANE(s, k, L_PR) = c - e * sn;
        LANE(s, k, L_PI) = sn + e * c;
    }
}

/* The sums of every support, and first (TURN) P turned by one step plus delta (P R, then
 * P (1 + i w v delta) for the host's rounding of t), in one pass over the lines. Lane l of
 * the four (line k = 4 b + l of block b) has its own running sums over the blocks, in block
 * order; the four lanes' sums are added at the end as (l0 + l1) + (l2 + l3). A kernel of
 * width W (1: plain C, 2: SSE2 or NEON, 4: AVX) does lanes off .. off + W - 1 of every block
 * in one pass, for off = 0, W, ...: each lane sees the same IEEE operations in the same order
 * whatever the width, so every kernel, platform and compiler gives the same bits (no fused
 * multiply-add: -ffp-contract=off). Written once as a macro over the width's type V. */
#define LINES_PASS(V, W, TURN)                                                                   \
    for (size_t b = 0; b < nb; b++) {                                                            \
        double *p = lanes + b * LANE_DOUBLES + off;                                              \
        V pr, pi, wk;                                                                            \
        memcpy(&pr, p + L_PR, sizeof pr);                                                        \
        memcpy(&pi, p + L_PI, sizeof pi);                                                        \
        memcpy(&wk, p + L_W, sizeof wk);                                                         \
        if (TURN) {                                                                              \
            V rr, ri;                                                                            \
            memcpy(&rr, p + L_RR, sizeof rr);                                                    \
            memcpy(&ri, p + L_RI, sizeof ri);                                                    \
            const V tr = pr * rr - pi * ri, ti = pr * ri + pi * rr;                              \
            const V ek = wk * e;                                                                 \
            pr = tr - ek * ti;                                                                   \
            pi = ti + ek * tr;                                                                   \
            memcpy(p + L_PR, &pr, sizeof pr);                                                    \
            memcpy(p + L_PI, &pi, sizeof pi);                                                    \
        }                                                                                        \
        const V qr = wk * pr, qi = wk * pi, q2r = wk * qr, q2i = wk * qi;                       \
        for (int j = 0; j < 4; j++) {                                                            \
            V dr, di;                                                                            \
            memcpy(&dr, p + L_D + 8 * j, sizeof dr);                                             \
            memcpy(&di, p + L_D + 8 * j + 4, sizeof di);                                         \
            zs[j] = zs[j] + (dr * pr - di * pi);                                                 \
            ds[j] = ds[j] + (dr * qi + di * qr);                                                 \
            as[j] = as[j] + (dr * q2r - di * q2i);                                               \
        }                                                                                        \
    }

#define DEFINE_LINES_SUM(NAME, ATTR, V, W, SPLAT)                                                \
    ATTR static void NAME(double *lanes, size_t nb, int turn, double e_, double zl[4][4],        \
                          double dl[4][4], double al[4][4]) {                                    \
        const V e = SPLAT(e_), zero = SPLAT(0.0);                                                \
        for (int off = 0; off < 4; off += W) {                                                   \
            V zs[4], ds[4], as[4];                                                               \
            for (int j = 0; j < 4; j++) zs[j] = ds[j] = as[j] = zero;                            \
            if (turn) { LINES_PASS(V, W, 1) } else { LINES_PASS(V, W, 0) }                       \
            for (int j = 0; j < 4; j++) {                                                        \
                memcpy(&zl[j][off], &zs[j], sizeof zs[j]);                                       \
                memcpy(&dl[j][off], &ds[j], sizeof ds[j]);                                       \
                memcpy(&al[j][off], &as[j], sizeof as[j]);                                       \
            }                                                                                    \
        }                                                                                        \
    }

#define SPLAT1(a) (a)
#if (defined(__GNUC__) || defined(__clang__)) && !defined(SOURCES_SCALAR)
typedef double V2 __attribute__((vector_size(16)));
#define SPLAT2(a) ((V2){(a), (a)})
DEFINE_LINES_SUM(lines_sum_base, , V2, 2, SPLAT2)
#define SOURCES_BASE_WIDTH 2
#else
DEFINE_LINES_SUM(lines_sum_base, , double, 1, SPLAT1)
#define SOURCES_BASE_WIDTH 1
#endif

/* x86 CPUs with AVX (since 2011): four lines per instruction, chosen when the source is made
 * (cpu_has_avx). The binaries stay built for the baseline x86_64 (SSE2), which runs the
 * kernel above. */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(SOURCES_SCALAR) && !defined(SOURCES_NO_AVX) \
    && (defined(__x86_64__) || defined(__i386__))
#define SOURCES_HAVE_AVX 1
#include <cpuid.h>
typedef double V4 __attribute__((vector_size(32)));
#define SPLAT4(a) ((V4){(a), (a), (a), (a)})
DEFINE_LINES_SUM(lines_sum_avx, __attribute__((target("avx"))), V4, 4, SPLAT4)

/* AVX in the CPU (CPUID.1:ECX.AVX) and its registers saved by the OS (OSXSAVE, XCR0 bits 1, 2) */
static int cpu_has_avx(void) {
    unsigned a, b, c, d, lo, hi;
    if (!__get_cpuid(1, &a, &b, &c, &d) || !(c & bit_AVX) || !(c & bit_OSXSAVE)) return 0;
    __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
    (void)hi;
    return (lo & 6u) == 6u;
}
#else
static int cpu_has_avx(void) { return 0; }
#endif

static int lines_kernel_width(void) { return cpu_has_avx() ? 4 : SOURCES_BASE_WIDTH; }

static void tracks_sum(const Source *s, int turn, double delta, double z[4], double dz[4],
                       double ddz[4]) {
    double zl[4][4], dl[4][4], al[4][4];
    const size_t nb = s->K4 / 4;
    const double e = s->vehicle.v * delta;
#ifdef SOURCES_HAVE_AVX
    if (s->clock->width == 4) lines_sum_avx(s->lanes, nb, turn, e, zl, dl, al);
    else
#endif
        lines_sum_base(s->lanes, nb, turn, e, zl, dl, al);
    for (int j = 0; j < 4; j++) {
        z[j] = (zl[j][0] + zl[j][1]) + (zl[j][2] + zl[j][3]);
        dz[j] = -((dl[j][0] + dl[j][1]) + (dl[j][2] + dl[j][3]));   /* d/dx Re(D e^{iwx}) = -w Im(..) */
        ddz[j] = -((al[j][0] + al[j][1]) + (al[j][2] + al[j][3]));  /* d2/dx2: -w^2 Re(..) */
    }
}

static void tracks_eval(const Source *s, double t, double h[4], double dh[4], double ddh[4]) {
    SourceClock *c = s->clock;
    const double v = s->vehicle.v, step = t - c->t;
    int turn = 0;
    if (c->have_p && step == 0.0) {
        /* the same time again (outputs read twice): P holds it */
    } else if (c->have_p && c->dt > 0 && fabs(step - c->dt) <= 1e-9 * c->dt
               && c->steps < REANCHOR_STEPS) {
        if (!c->have_r) {   /* the second step of this size: worth a rotation */
            for (size_t k = 0; k < s->K; k++) {
                const double a = s->w[k] * (v * c->dt);
                LANE(s, k, L_RR) = cos(a);
                LANE(s, k, L_RI) = sin(a);
            }
            c->have_r = 1;
        }
        turn = 1;
        c->steps++;
    } else {
        const int same_step = c->have_p && c->dt > 0 && fabs(step - c->dt) <= 1e-9 * c->dt;
        if (!same_step) {   /* a new step size (or none yet): its rotation when it recurs */
            c->dt = (c->have_p && step > 0) ? step : 0.0;
            c->have_r = 0;
        }
        phasors_at(s, t);
        c->have_p = 1;
        c->steps = 0;
    }
    const double delta = turn ? step - c->dt : 0.0;
    c->t = t;
    double z[4], dz[4], ddz[4];
    tracks_sum(s, turn, delta, z, dz, ddz);
    for (int j = 0; j < 4; j++) {
        h[j] = z[j];
        dh[j] = v * dz[j];   /* TrackProfile.dh */
        ddh[j] = (v * v) * ddz[j];   /* TrackProfile.ddh */
    }
}

void source_eval(const Source *s, double t, double h[4], double dh[4], double ddh_out[4]) {
    double unused[4];
    double *ddh = ddh_out ? ddh_out : unused;
    if (s->kind == SOURCE_HEAVISIDE) {
        const int on = reached(t, s->t_step);
        for (int j = 0; j < 4; j++) {
            h[j] = on ? s->amplitude * s->mask[j] : 0.0;
            dh[j] = ddh[j] = 0.0;
        }
        return;
    }
    if (s->kind == SOURCE_NONE) {
        for (int j = 0; j < 4; j++) h[j] = dh[j] = ddh[j] = NAN;
        return;
    }
    if (s->kind == SOURCE_ISO8608 || s->kind == SOURCE_RAIL) {
        tracks_eval(s, t, h, dh, ddh);
        return;
    }
    const double v = s->vehicle.v;
    for (int j = 0; j < 4; j++) {
        const double x = s->vehicle.s0 + v * t + s->X[j];   /* Vehicle.positions */
        const int side = SIDE_OF_SUPPORT[j];
        double z = 0.0, dz = 0.0, ddz = 0.0;
        switch (s->kind) {
        case SOURCE_OBSTACLES:
            for (size_t i = 0; i < s->n_obstacles; i++) {
                const SourceObstacle *o = &s->obstacles[i];
                if (!o->on[side]) continue;
                double zi, dzi, ddzi;
                obstacle_eval(o, x, &zi, &dzi, &ddzi);
                z = z + zi;
                dz = dz + dzi;
                ddz = ddz + ddzi;
            }
            break;
        case SOURCE_HARMONIC: {   /* HarmonicTrack: A sin(2 pi s / L + phase), A 2 pi / L cos(..) */
            const double A = s->track_amplitude[side], L = s->wavelength[side];
            const double arg = TWO_PI * x / L + s->phase[side];
            z = A * sin(arg);
            dz = A * 2 * M_PI / L * cos(arg);
            const double k = TWO_PI / L;   /* HarmonicTrack.ddz */
            ddz = -A * k * k * sin(arg);
            break;
        }
        default:
            table_eval(s, side, x, &z, &dz, &ddz);
            break;
        }
        h[j] = z;
        dh[j] = v * dz;   /* TrackProfile.dh */
        ddh[j] = (v * v) * ddz;   /* TrackProfile.ddh */
    }
}

void source_eval_many(const Source *s, const double *t, size_t n, double *h, double *dh,
                      double *ddh) {
    for (size_t i = 0; i < n; i++)
        source_eval(s, t[i], h + 4 * i, dh + 4 * i, ddh ? ddh + 4 * i : NULL);
}

int source_kernel_width(const Source *s) {
    return (s->kind == SOURCE_ISO8608 || s->kind == SOURCE_RAIL) ? s->clock->width : 0;
}

int source_lines(const Source *s, size_t *K, const double *arrays[5]) {
    if (s->kind != SOURCE_ISO8608 && s->kind != SOURCE_RAIL) return -1;
    *K = s->K;
    arrays[0] = s->n;
    arrays[1] = s->cr[0]; arrays[2] = s->ci[0];
    arrays[3] = s->cr[1]; arrays[4] = s->ci[1];
    return 0;
}
