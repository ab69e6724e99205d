/* model.c of the track-source FMUs: one for every source kind of plate3dof.profiles (SOURCE_KIND
 * in config.h), the profile computed by sources.c. Outputs h1..h4, dh1..dh4, ddh1..ddh4 at st.time: after
 * initialization the values at the start time, after doStep(t, dt) those at t + dt (the glue sets
 * st.time = t + dt), the timing convention of the pythonfmu sources. Parameters are all fixed:
 * the profile is built once they are final, refused with the reason (parameter, value, rule) at
 * exitInitializationMode and at every step while it cannot be built. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#include "sources.h"

static const unsigned PAR_VR[N_PAR] = PAR_VRS;
static const unsigned OUT_VR[N_OUT] = OUT_VRS;

/* the profile and the parameter values it was built from */
typedef struct {
    Source source;
    int valid;
    double values[N_VARIABLES];
    char strings[N_STRINGS > 0 ? N_STRINGS : 1][STRING_LEN];
} Cache;

static Cache *cache(ModelInstance *comp) {
    if (!comp->modelCache) comp->modelCache = calloc(1, sizeof(Cache));
    return (Cache *)comp->modelCache;
}

static int same_parameters(const Cache *c, const ModelInstance *comp) {
    for (int i = 0; i < N_PAR; i++) {
        const VariableInfo *v = &VARIABLES[PAR_VR[i]];
        if (v->type == TYPE_STRING) {
            if (strcmp(c->strings[v->string_index], comp->st.strings[v->string_index])) return 0;
        } else if (memcmp(&c->values[PAR_VR[i]], &comp->st.values[PAR_VR[i]], sizeof(double))) {
            return 0;
        }
    }
    return 1;
}

/* (Re)build the profile from the parameters in st; 1 if it could be built. */
static int build(ModelInstance *comp, char *failure, size_t len) {
    Cache *c = cache(comp);
    if (!c) {
        if (failure && len) strncpy(failure, "out of memory for the source's profile", len - 1);
        return 0;
    }
    if (c->valid && same_parameters(c, comp)) return 1;
    SourceValue v[N_PAR];
    for (int i = 0; i < N_PAR; i++) {
        const VariableInfo *info = &VARIABLES[PAR_VR[i]];
        const double x = comp->st.values[PAR_VR[i]];
        v[i].real = x;
        v[i].integer = (int64_t)x;   /* Integers are held as exact doubles */
        v[i].string = info->type == TYPE_STRING ? comp->st.strings[info->string_index] : NULL;
    }
    char msg[SOURCE_MSG_LEN];
    c->valid = source_make(&c->source, (SourceKind)SOURCE_KIND, v, N_PAR, comp->resourcePath,
                           NULL, msg, sizeof msg) == 0;
    memcpy(c->values, comp->st.values, sizeof c->values);
    memcpy(c->strings, comp->st.strings, sizeof c->strings);
    if (!c->valid && failure && len) {
        strncpy(failure, msg, len - 1);
        failure[len - 1] = '\0';
    }
    return c->valid;
}

void model_reset(ModelInstance *comp) { (void)comp; }

bool model_parameters(ModelInstance *comp, char *failure, size_t len) {
    return build(comp, failure, len) != 0;
}

void model_initialize(ModelInstance *comp) { (void)comp; }

void model_invalid_outputs(ModelInstance *comp) {
    for (int i = 0; i < N_OUT; i++) comp->st.values[OUT_VR[i]] = NAN;
}

void model_outputs(ModelInstance *comp) {
    double h[4], dh[4], ddh[4];
    /* after an FMU state from other parameters was restored, the profile follows them */
    if (!build(comp, NULL, 0)) { model_invalid_outputs(comp); return; }
    source_eval(&((Cache *)comp->modelCache)->source, comp->st.time, h, dh, ddh);
    for (int j = 0; j < 4; j++) {
        comp->st.values[OUT_VR[j]] = h[j];
        comp->st.values[OUT_VR[4 + j]] = dh[j];
        comp->st.values[OUT_VR[8 + j]] = ddh[j];
    }
}

Status model_do_step(ModelInstance *comp, double dt, char *failure, size_t len) {
    (void)dt;
    return build(comp, failure, len) ? OK : Error;   /* the outputs follow st.time */
}

void model_free(ModelInstance *comp) {
    Cache *c = (Cache *)comp->modelCache;
    if (!c) return;
    source_free(&c->source);
    free(c);
    comp->modelCache = NULL;
}

void model_get_states(const ModelInstance *comp, double x[]) { (void)comp; (void)x; }
void model_set_states(ModelInstance *comp, const double x[]) { (void)comp; (void)x; }
void model_get_derivatives(ModelInstance *comp, double dx[]) { (void)comp; (void)dx; }

bool model_partial(const ModelInstance *comp, ValueReference unknown, ValueReference known,
                   double *value) {
    (void)comp; (void)unknown; (void)known; (void)value;
    return false;   /* no inputs */
}
