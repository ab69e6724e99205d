/* sources.h: the track-profile sources of plate3dof.profiles in C, no FMI.
 *
 * Every source kind of plate3dof.profiles.SOURCES, computing what the Python profile computes,
 * operation for operation, so that h and dh agree to rounding:
 *   heaviside  h_j = amplitude mask_j H(t - t_step), dh = 0           (profiles/heaviside.py)
 *   obstacles  step, ramp, wedge, bump, pothole per side, from the text form (obstacles.py)
 *   harmonic   amplitude sin(2 pi s / wavelength + phase) per track   (harmonic.py)
 *   iso8608    ISO 8608 road, harmonic superposition                    (random_track.py)
 *   rail       FRA 1..6 / German low, high track with cross-level       (random_track.py)
 *   csv        table distance,left,right, scipy's PCHIP, held at the ends (measured.py)
 * The random tracks draw their phases from numpy's default_rng(seed) (SeedSequence + PCG64 +
 * Generator.uniform), reproduced here bit for bit, so a native source needs no lines file:
 * the same parameters give the same harmonics as the Python profile.
 *
 * Track sources map two tracks z(s) to the supports as plate3dof.profiles.base: support j is
 * at s0 + v t + X_j, X = (lx1, -lx2, -lx3, lx4); supports 1, 2 on the left track, 3, 4 on the
 * right; h_j = z(s_j), dh_j = v z'(s_j). Steps (in time or along the track) count as reached
 * within EVENT_RTOL relative (base.EVENT_RTOL). The constants and the parameter order come
 * from source_tables.h, generated from the Python tables (plate3dof.cosim.native_sources).
 *
 * No global mutable state, no printing; the heap is used only when a source is made (the
 * obstacle list, the harmonics, the table), through the caller's allocator, never per
 * evaluation. Errors come back as nonzero with a message in the caller's buffer in the form
 * "parameter NAME = VALUE breaks the rule: RULE" (the Python ParameterError text).
 */
#ifndef PLATE3DOF_SOURCES_H
#define PLATE3DOF_SOURCES_H

#include <stddef.h>
#include <stdint.h>

#define SOURCE_MSG_LEN 512

typedef enum {
    SOURCE_NONE = 0, SOURCE_HEAVISIDE, SOURCE_OBSTACLES, SOURCE_HARMONIC, SOURCE_ISO8608,
    SOURCE_RAIL, SOURCE_CSV
} SourceKind;

/* Memory for a source, called only while it is made and freed (FMI 2: the host's callbacks). */
typedef struct {
    void *(*allocate)(void *env, size_t n, size_t size);   /* zeroed, like calloc */
    void (*release)(void *env, void *p);
    void *env;
} SourceAllocator;

/* Speed and support geometry, named as the plate's parameters (base.Vehicle). */
typedef struct {
    double v, s0;
    double lx[4], ly[4];
} SourceVehicle;

typedef struct {
    int kind;                   /* OBSTACLE_STEP, ... (source_tables.h, obstacles.KINDS order) */
    double x, height, length;   /* height: the depth for a pothole (positive down) */
    int on[2];                  /* lies on the left (on[0]) / right (on[1]) track */
} SourceObstacle;

typedef struct {
    SourceKind kind;
    SourceVehicle vehicle;
    double X[4];                 /* support positions along the track from C */
    /* heaviside */
    double mask[4], amplitude, t_step;
    /* obstacles */
    size_t n_obstacles;
    SourceObstacle *obstacles;
    /* harmonic: per track (left, right) */
    double wavelength[2], track_amplitude[2], phase[2];
    /* random tracks: K lines w_k = 2 pi n_k, per track z = sum cos(w s) cr - sum sin(w s) ci,
     * z' = sum cos(w s) dcr - sum sin(w s) dci with (dcr + i dci) = i w (cr + i ci) */
    size_t K;
    double *n, *w, *cr[2], *ci[2], *dcr[2], *dci[2];
    /* ... evaluated per step by a phasor recurrence (sources.c, "random tracks per step"):
     * D = C e^{i w X_j} per line and support, the phasor P = e^{i w x} of x = s0 + v t, the
     * rotation R = e^{i w v dt} of one step, in blocks of four lines (sources.c, LANE); a
     * cache, written also through a const Source (it changes how, never what, source_eval
     * computes) */
    size_t K4;                   /* K rounded up to a multiple of 4 */
    double *lanes;
    struct SourceClock *clock;
    /* csv: N samples, per track the PCHIP polynomial c0 u^3 + c1 u^2 + c2 u + c3 on
     * [x_i, x_i+1) and its derivative coefficients 3 c0, 2 c1, c2 */
    size_t N;
    double *xs, *pc[2][4], *pd[2][3];
    /* the one heap block holding every array above */
    void *block;
    SourceAllocator allocator;
} Source;

/* One parameter value: the member of the parameter's type (Real, Integer, String). */
typedef struct {
    double real;
    int64_t integer;
    const char *string;
} SourceValue;

/* Make the source `kind` from its parameter values, given in the order of its SourceSpec
 * table (source_tables.h: HEAVISIDE_case, ..., HEAVISIDE_N_PAR; n_values must be that count).
 * resources: the folder holding the example CSV (used when the csv source's file is empty),
 * may be NULL. al: NULL for calloc/free. First frees what s held; on error s is left empty
 * (kind SOURCE_NONE) and msg holds the reason. Returns 0 on success. */
int source_make(Source *s, SourceKind kind, const SourceValue *values, size_t n_values,
                const char *resources, const SourceAllocator *al, char *msg, size_t len);

/* A zeroed source owns nothing; source_free releases what source_make took. */
void source_free(Source *s);

/* Outputs at time t: h[4] [m], dh[4] [m/s], ddh[4] [m/s2] (the profile's exact second
 * derivative, Profile.ddh; NULL: not wanted). s must have been made successfully. A random
 * track at a constant step (each t the previous one plus the same dt, to 1e-9 relative) costs
 * one complex rotation per line, any other t one cos/sin per line: the source is not to be
 * evaluated from two threads at once. */
void source_eval(const Source *s, double t, double h[4], double dh[4], double ddh[4]);

/* source_eval at n times, h, dh and ddh row-major [n][4] (ddh may be NULL; for tests and
 * benchmarks). */
void source_eval_many(const Source *s, const double *t, size_t n, double *h, double *dh,
                      double *ddh);

/* Random tracks: K and the arrays n, cr[0], ci[0], cr[1], ci[1] (into arrays[5]); -1 if s
 * is no random track. For the tests that hold the lines equal to the Python profile's. */
int source_lines(const Source *s, size_t *K, const double *arrays[5]);

/* numpy's default_rng(seed).uniform(low, high, n) into out[n] (seed >= 0), for the tests. */
void source_rng_uniform(uint64_t seed, double low, double high, size_t n, double *out);

/* Random tracks: the width of the per-step kernel chosen when s was made: 4 (AVX, on x86 CPUs
 * that have it), 2 (SSE2 / NEON vector types), 1 (plain C); 0 if s is no random track. All
 * give the same bits; for the tests that hold them equal. */
int source_kernel_width(const Source *s);

size_t source_sizeof(void);   /* sizeof(Source), for hosts that allocate it (ctypes) */

#endif
