/* Writes the FMI 2.0 modelDescription.xml from the variables table (variables.h): the build runs it, so the
 * XML can never disagree with the code.  Usage: gen_model_description OUTPUT.xml
 * With --fmi3 it writes the FMI 3.0 model description of WallMo3 (arrays from variables3.c) and the FMI 3.0
 * sources/buildDescription.xml:  gen_model_description --fmi3 modelDescription.xml buildDescription.xml
 * With --fmi3-scalar the same for WallMo3s, the FMI 3.0 FMU without arrays (every row a scalar, FMI 2.0 names). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"
#include "variables.h"
#include "variables3.h"

typedef struct {
    const char *name, *causality, *variability, *initial, *start, *unit, *deps, *description;
    int is_real;
    double min, max;                 /* infinite: no bound */
    const char *min_text, *max_text; /* the table's digits, for the XML */
} Row;

#define WM_ROW_REAL(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, MIN, MAX, INTERVAL, UNIT, FIELD, DEPS, \
                    DESCRIPTION)                                                                               \
    {NAME, #CAUSALITY, #VARIABILITY, #INITIAL, #START, UNIT, DEPS, DESCRIPTION, 1, MIN, MAX, #MIN, #MAX},
#define WM_ROW_BOOLEAN(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, MIN, MAX, INTERVAL, UNIT, FIELD, DEPS, \
                       DESCRIPTION)                                                                               \
    {NAME, #CAUSALITY, #VARIABILITY, #INITIAL, #START, UNIT, DEPS, DESCRIPTION, 0, MIN, MAX, #MIN, #MAX},
static const Row rows[] = {WM_REALS(WM_ROW_REAL) WM_BOOLEANS(WM_ROW_BOOLEAN)};

static const struct {
    const char *state, *derivative;
} states[] = {
#define WM_STATE_ROW(STATE, DERIVATIVE) {STATE, DERIVATIVE},
    WM_STATES(WM_STATE_ROW)
#undef WM_STATE_ROW
};

/* SI base-unit exponents of every unit the table uses. */
static const struct {
    const char *name;
    int kg, m, s, rad;
} units[] = {{"s", 0, 0, 1, 0},          {"m", 0, 1, 0, 0},         {"kg", 1, 0, 0, 0},
             {"rad", 0, 0, 0, 1},        {"m/s", 0, 1, -1, 0},      {"rad/s", 0, 0, -1, 1},
             {"m/s2", 0, 1, -2, 0},      {"rad/s2", 0, 0, -2, 1},   {"N", 1, 1, -2, 0},
             {"N.m", 1, 2, -2, 0},       {"kg.m2", 1, 2, 0, 0},     {"N.s/m", 1, 0, -1, 0},
             {"N.m.s/rad", 1, 2, -1, -1}, {"N/m", 1, 0, -2, 0},     {"N.m/rad", 1, 2, -2, -1}};

#define N_ROWS (sizeof rows / sizeof rows[0])
#define N_UNITS (sizeof units / sizeof units[0])
#define N_STATES (sizeof states / sizeof states[0])

static int index_of(const char *name) {
    for (size_t i = 0; i < N_ROWS; i++)
        if (strcmp(rows[i].name, name) == 0) return (int)i + 1;
    fprintf(stderr, "gen_model_description: unknown variable '%s' in the table\n", name);
    return -1;
}

static void put_escaped(FILE *f, const char *s) {
    for (; *s; s++) {
        switch (*s) {
            case '&': fputs("&amp;", f); break;
            case '<': fputs("&lt;", f); break;
            case '>': fputs("&gt;", f); break;
            case '"': fputs("&quot;", f); break;
            default: fputc(*s, f);
        }
    }
}

/* A space-separated list of names as the indices ModelStructure wants; 0 on success. */
static int put_dependencies(FILE *f, const char *deps) {
    char buf[512];
    snprintf(buf, sizeof buf, "%s", deps);
    const char *sep = "";
    for (char *tok = strtok(buf, " "); tok; tok = strtok(NULL, " ")) {
        const int idx = index_of(tok);
        if (idx < 0) return 1;
        fprintf(f, "%s%d", sep, idx);
        sep = " ";
    }
    return 0;
}

static const char *derivative_of(const char *name) {
    for (size_t i = 0; i < N_STATES; i++)
        if (strcmp(states[i].derivative, name) == 0) return states[i].state;
    return NULL;
}

static int unit_used(size_t u) {
    for (size_t i = 0; i < N_ROWS; i++)
        if (strcmp(rows[i].unit, units[u].name) == 0) return 1;
    return 0;
}

static int has_start(const Row *r) {
    return strcmp(r->initial, "exact") == 0 || strcmp(r->initial, "approx") == 0 || strcmp(r->causality, "input") == 0;
}

/* min and max as the table writes them; FMI's bounds are inclusive, so an open end is given as its closed
 * hull and the FMU's own check refuses the end itself (variables.h).  lo and hi are the rows the bounds come from:
 * for an FMI 3.0 array, whose one min and max must hold for every element, the rows with the loosest bounds. */
static void put_range(FILE *f, const Row *lo, const Row *hi) {
    if (isfinite(lo->min)) fprintf(f, " min=\"%s\"", lo->min_text);
    if (isfinite(hi->max)) fprintf(f, " max=\"%s\"", hi->max_text);
}

static int write_variables(FILE *f) {
    fputs("  <ModelVariables>\n", f);
    for (size_t i = 0; i < N_ROWS; i++) {
        const Row *r = &rows[i];
        fprintf(f, "    <!-- %zu --><ScalarVariable name=\"%s\" valueReference=\"%zu\" causality=\"%s\" variability=\"%s\"", i + 1,
                r->name, i, r->causality, r->variability);
        if (strcmp(r->initial, "none") != 0 && strcmp(r->causality, "parameter") != 0)
            fprintf(f, " initial=\"%s\"", r->initial);
        fputs(" description=\"", f);
        put_escaped(f, r->description);
        fputs("\">\n      ", f);
        if (r->is_real) {
            fputs("<Real", f);
            if (r->unit[0]) fprintf(f, " unit=\"%s\"", r->unit);
            const char *state = derivative_of(r->name);
            if (state) {
                const int idx = index_of(state);
                if (idx < 0) return 1;
                fprintf(f, " derivative=\"%d\"", idx);
            }
        } else {
            fputs("<Boolean", f);
        }
        if (has_start(r)) fprintf(f, " start=\"%s\"", r->start);
        if (r->is_real) put_range(f, r, r);
        fputs("/>\n    </ScalarVariable>\n", f);
    }
    fputs("  </ModelVariables>\n", f);
    return 0;
}

static int write_structure(FILE *f) {
    fputs("  <ModelStructure>\n    <Outputs>\n", f);
    for (size_t i = 0; i < N_ROWS; i++) {
        if (strcmp(rows[i].causality, "output") != 0) continue;
        fprintf(f, "      <Unknown index=\"%zu\" dependencies=\"", i + 1);
        if (put_dependencies(f, rows[i].deps)) return 1;
        fputs("\"/>\n", f);
    }
    fputs("    </Outputs>\n    <Derivatives>\n", f);
    for (size_t i = 0; i < N_STATES; i++) {
        const int idx = index_of(states[i].derivative);
        if (idx < 0) return 1;
        fprintf(f, "      <Unknown index=\"%d\" dependencies=\"", idx);
        if (put_dependencies(f, rows[idx - 1].deps)) return 1;
        fputs("\"/>\n", f);
    }
    fputs("    </Derivatives>\n    <InitialUnknowns>\n", f);
    /* Outputs, calculated parameters, and the states and derivatives, all calculated at initialisation; every
     * one depends on all the parameters, so the dependencies attribute is left out (FMI 2.0, 2.2.8). */
    for (size_t i = 0; i < N_ROWS; i++) {
        const Row *r = &rows[i];
        const int listed = strcmp(r->causality, "output") == 0 || strcmp(r->causality, "calculatedParameter") == 0 ||
                           derivative_of(r->name) != NULL;
        if (listed) fprintf(f, "      <Unknown index=\"%zu\"/>\n", i + 1);
    }
    fputs("    </InitialUnknowns>\n  </ModelStructure>\n", f);
    return 0;
}

/* ---------------------------------------------------------------- FMI 3.0 */

static Wm3Layout layout3;

/* The FMI 3.0 value reference of the variable that holds the named row; -1 if unknown. */
static long vr3_of(const char *name) {
    const int idx = index_of(name);
    if (idx < 0) return -1;
    return (long)layout3.var[layout3.var_of_row[idx - 1]].first;
}

/* The FMI 3.0 dependencies of variable v: the union of its rows' dependencies, as value references. */
static int put_dependencies3(FILE *f, const Wm3Variable *v) {
    long seen[WM_N_VARIABLES];
    size_t n_seen = 0;
    const char *sep = "";
    for (unsigned k = 0; k < v->count; k++) {
        char buf[512];
        snprintf(buf, sizeof buf, "%s", rows[v->first + k].deps);
        for (char *tok = strtok(buf, " "); tok; tok = strtok(NULL, " ")) {
            const long vr = vr3_of(tok);
            if (vr < 0) return 1;
            size_t j = 0;
            while (j < n_seen && seen[j] != vr) j++;
            if (j < n_seen) continue;
            seen[n_seen++] = vr;
            fprintf(f, "%s%ld", sep, vr);
            sep = " ";
        }
    }
    return 0;
}

static int write_variables3(FILE *f) {
    fputs("  <ModelVariables>\n", f);
    for (unsigned i = 0; i < layout3.n; i++) {
        const Wm3Variable *v = &layout3.var[i];
        const Row *r = &rows[v->first];
        char name[128];
        wm3_base_name(&layout3, v->first, name, sizeof name);
        int same_unit = 1;
        for (unsigned k = 1; k < v->count; k++) same_unit &= strcmp(rows[v->first + k].unit, r->unit) == 0;
        fprintf(f, "    <%s name=\"%s\" valueReference=\"%u\" causality=\"%s\" variability=\"%s\"",
                r->is_real ? "Float64" : "Boolean", name, v->first, r->causality, r->variability);
        if (strcmp(r->initial, "none") != 0 && strcmp(r->causality, "parameter") != 0)
            fprintf(f, " initial=\"%s\"", r->initial);
        fputs(" description=\"", f);
        if (v->count == 1) {
            put_escaped(f, r->description);
        } else {
            for (unsigned k = 0; k < v->count; k++) {
                const Row *e = &rows[v->first + k];
                fprintf(f, "%s[%u] ", k ? "; " : "", k + 1);
                put_escaped(f, e->description);
                if (!same_unit && e->unit[0]) fprintf(f, " (%s)", e->unit);
            }
        }
        fputc('"', f);
        if (r->is_real && same_unit && r->unit[0]) fprintf(f, " unit=\"%s\"", r->unit);
        if (r->is_real) {
            const char *state = derivative_of(r->name);
            if (state) {
                const long vr = vr3_of(state);
                if (vr < 0) return 1;
                /* Element k of this array must be the derivative of element k of the state array. */
                for (unsigned k = 0; k < v->count; k++) {
                    const char *sk = derivative_of(rows[v->first + k].name);
                    if (!sk || index_of(sk) - 1 != (int)vr + (int)k) {
                        fprintf(stderr, "gen_model_description: %s is not the derivative of an array element by element\n",
                                name);
                        return 1;
                    }
                }
                fprintf(f, " derivative=\"%ld\"", vr);
            }
        }
        if (has_start(r)) {
            fputs(" start=\"", f);
            for (unsigned k = 0; k < v->count; k++) fprintf(f, "%s%s", k ? " " : "", rows[v->first + k].start);
            fputc('"', f);
        }
        if (r->is_real) {
            /* q_min is [-pi, pi] rad for joints 1 and 3 and [0, 5] m for joint 2, so the array says [-pi, 5];
             * the FMU checks each element against its own row. */
            const Row *lo = r, *hi = r;
            for (unsigned k = 1; k < v->count; k++) {
                const Row *e = &rows[v->first + k];
                if (e->min < lo->min) lo = e;
                if (e->max > hi->max) hi = e;
            }
            put_range(f, lo, hi);
        }
        if (v->count > 1)
            fprintf(f, ">\n      <Dimension start=\"%u\"/>\n    </%s>\n", v->count, r->is_real ? "Float64" : "Boolean");
        else
            fputs("/>\n", f);
    }
    static const char *z_attributes = "causality=\"local\" variability=\"continuous\" initial=\"calculated\"";
    if (layout3.arrays) {
        fprintf(f, "    <Float64 name=\"%s\" valueReference=\"%d\" %s description=\"%s\">\n      <Dimension "
                   "start=\"%d\"/>\n    </Float64>\n",
                WM3_EVENT_INDICATORS_NAME, WM3_VR_EVENT_INDICATORS, z_attributes, WM3_EVENT_INDICATORS_DESCRIPTION,
                WM_NZ);
    } else {
        for (unsigned k = 0; k < layout3.n_z; k++)
            fprintf(f, "    <Float64 name=\"%s[%u]\" valueReference=\"%u\" %s description=\"%s; element %u of %d\"/>\n",
                    WM3_EVENT_INDICATORS_NAME, k + 1, WM3_VR_EVENT_INDICATORS + k, z_attributes,
                    WM3_EVENT_INDICATORS_DESCRIPTION, k + 1, WM_NZ);
    }
    fputs("  </ModelVariables>\n", f);
    return 0;
}

static int write_structure3(FILE *f) {
    fputs("  <ModelStructure>\n", f);
    for (unsigned i = 0; i < layout3.n; i++) {
        const Wm3Variable *v = &layout3.var[i];
        if (strcmp(rows[v->first].causality, "output") != 0) continue;
        fprintf(f, "    <Output valueReference=\"%u\" dependencies=\"", v->first);
        if (put_dependencies3(f, v)) return 1;
        fputs("\"/>\n", f);
    }
    for (unsigned i = 0; i < layout3.n; i++) {
        const Wm3Variable *v = &layout3.var[i];
        if (!rows[v->first].is_real || !derivative_of(rows[v->first].name)) continue;
        fprintf(f, "    <ContinuousStateDerivative valueReference=\"%u\" dependencies=\"", v->first);
        if (put_dependencies3(f, v)) return 1;
        fputs("\"/>\n", f);
    }
    /* As in FMI 2.0: every initial unknown depends on all the parameters, so dependencies are left out. */
    for (unsigned i = 0; i < layout3.n; i++) {
        const Row *r = &rows[layout3.var[i].first];
        const int listed = strcmp(r->causality, "output") == 0 || strcmp(r->causality, "calculatedParameter") == 0 ||
                           (r->is_real && derivative_of(r->name) != NULL);
        if (listed) fprintf(f, "    <InitialUnknown valueReference=\"%u\"/>\n", layout3.var[i].first);
    }
    for (unsigned k = 0; k < layout3.n_z; k++)
        fprintf(f, "    <EventIndicator valueReference=\"%u\"/>\n", WM3_VR_EVENT_INDICATORS + k);
    fputs("  </ModelStructure>\n", f);
    return 0;
}

static int write_fmi3(const char *md_path, const char *build_path, bool arrays) {
    wm3_layout(&layout3, arrays);
    const char *id = arrays ? "WallMo3" : "WallMo3s";
    FILE *b = fopen(build_path, "w");
    if (!b) {
        perror(build_path);
        return 1;
    }
    fprintf(b,
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<fmiBuildDescription fmiVersion=\"3.0\">\n"
            "  <BuildConfiguration modelIdentifier=\"%s\">\n"
            "    <SourceFileSet language=\"C99\">\n"
            "      <SourceFile name=\"model.c\"/>\n      <SourceFile name=\"variables.c\"/>\n"
            "      <SourceFile name=\"instance.c\"/>\n"
            "      <SourceFile name=\"variables3.c\"/>\n      <SourceFile name=\"fmi3.c\"/>\n%s"
            "    </SourceFileSet>\n    <Library name=\"m\"/>\n  </BuildConfiguration>\n</fmiBuildDescription>\n",
            id, arrays ? "" : "      <PreprocessorDefinition name=\"WM3_ARRAYS\" value=\"0\"/>\n");
    if (fclose(b) != 0) return 1;
    FILE *f = fopen(md_path, "w");
    if (!f) {
        perror(md_path);
        return 1;
    }
    char guid[WM_GUID_SIZE];
    wm3_token(arrays, guid);
    static const char *caps = "canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\" "
                              "providesDirectionalDerivatives=\"true\" providesAdjointDerivatives=\"true\"";
    fprintf(f,
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"WallMo\" instantiationToken=\"%s\"\n"
            "  description=\"Planar 3-joint arm of the WallMo wall-mounting robot (Sloth and Pedersen, IFAC 2017): "
            "clamped actuators, end stops, holding torque and tool pose%s\"\n"
            "  generationTool=\"WallMo fmu_src\" variableNamingConvention=\"structured\">\n",
            guid, arrays ? "" : "; without arrays, the FMI 2.0 names");
    fprintf(f, "  <ModelExchange modelIdentifier=\"%s\" %s needsCompletedIntegratorStep=\"false\"/>\n", id, caps);
    fprintf(f, "  <CoSimulation modelIdentifier=\"%s\" %s canHandleVariableCommunicationStepSize=\"true\" "
               "hasEventMode=\"false\" providesIntermediateUpdate=\"false\"/>\n", id, caps);
    fputs("  <UnitDefinitions>\n", f);
    for (size_t u = 0; u < N_UNITS; u++) {
        if (!unit_used(u)) continue;
        fprintf(f, "    <Unit name=\"%s\"><BaseUnit", units[u].name);
        if (units[u].kg) fprintf(f, " kg=\"%d\"", units[u].kg);
        if (units[u].m) fprintf(f, " m=\"%d\"", units[u].m);
        if (units[u].s) fprintf(f, " s=\"%d\"", units[u].s);
        if (units[u].rad) fprintf(f, " rad=\"%d\"", units[u].rad);
        fputs("/></Unit>\n", f);
    }
    fputs("  </UnitDefinitions>\n", f);
    fputs("  <LogCategories>\n"
          "    <Category name=\"logEvents\" description=\"Events: saturation and end-stop changes\"/>\n"
          "    <Category name=\"logStatusWarning\" description=\"Calls that return fmi3Warning\"/>\n"
          "    <Category name=\"logStatusError\" description=\"Calls that return fmi3Error: wrong state, bad arguments\"/>\n"
          "    <Category name=\"logCalls\" description=\"Every FMI call\"/>\n"
          "  </LogCategories>\n",
          f);
    fputs("  " WM_DEFAULT_EXPERIMENT "\n", f);
    if (write_variables3(f) || write_structure3(f)) {
        fclose(f);
        return 1;
    }
    fputs("</fmiModelDescription>\n", f);
    return fclose(f) == 0 ? 0 : 1;
}

int main(int argc, char **argv) {
    if (argc == 4 && strcmp(argv[1], "--fmi3") == 0) return write_fmi3(argv[2], argv[3], true);
    if (argc == 4 && strcmp(argv[1], "--fmi3-scalar") == 0) return write_fmi3(argv[2], argv[3], false);
    if (argc != 2) {
        fprintf(stderr, "usage: %s OUTPUT.xml | --fmi3 | --fmi3-scalar MODEL_DESCRIPTION.xml BUILD_DESCRIPTION.xml\n",
                argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "w");
    if (!f) {
        perror(argv[1]);
        return 1;
    }
    char guid[WM_GUID_SIZE];
    wm_guid(guid);
    /* Every source the FMU ships (CMakeLists.txt FMU_SOURCES), so that importers can rebuild it. */
    static const char *sources = "      <SourceFiles>\n        <File name=\"model.c\"/>\n        <File name=\"variables.c\"/>\n"
                                 "        <File name=\"instance.c\"/>\n"
                                 "        <File name=\"fmi2.c\"/>\n      </SourceFiles>\n";
    static const char *caps = "canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" "
                              "providesDirectionalDerivative=\"true\"";
    fprintf(f,
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"WallMo\" guid=\"%s\"\n"
            "  description=\"Planar 3-joint arm of the WallMo wall-mounting robot (Sloth and Pedersen, IFAC 2017): "
            "clamped actuators, end stops, holding torque and tool pose\"\n"
            "  generationTool=\"WallMo fmu_src\" variableNamingConvention=\"structured\" "
            "numberOfEventIndicators=\"%d\">\n",
            guid, WM_NZ);
    fprintf(f, "  <ModelExchange modelIdentifier=\"WallMo\" %s completedIntegratorStepNotNeeded=\"true\">\n%s"
               "  </ModelExchange>\n", caps, sources);
    fprintf(f, "  <CoSimulation modelIdentifier=\"WallMo\" %s canHandleVariableCommunicationStepSize=\"true\">\n%s"
               "  </CoSimulation>\n", caps, sources);
    fputs("  <UnitDefinitions>\n", f);
    for (size_t u = 0; u < N_UNITS; u++) {
        if (!unit_used(u)) continue;
        fprintf(f, "    <Unit name=\"%s\"><BaseUnit", units[u].name);
        if (units[u].kg) fprintf(f, " kg=\"%d\"", units[u].kg);
        if (units[u].m) fprintf(f, " m=\"%d\"", units[u].m);
        if (units[u].s) fprintf(f, " s=\"%d\"", units[u].s);
        if (units[u].rad) fprintf(f, " rad=\"%d\"", units[u].rad);
        fputs("/></Unit>\n", f);
    }
    fputs("  </UnitDefinitions>\n", f);
    fputs("  <LogCategories>\n"
          "    <Category name=\"logEvents\" description=\"Events: saturation and end-stop changes, mode changes\"/>\n"
          "    <Category name=\"logStatusWarning\" description=\"Calls that return fmi2Warning\"/>\n"
          "    <Category name=\"logStatusError\" description=\"Calls that return fmi2Error: wrong state, bad arguments\"/>\n"
          "    <Category name=\"logCalls\" description=\"Every FMI call with its arguments\"/>\n"
          "  </LogCategories>\n",
          f);
    fputs("  " WM_DEFAULT_EXPERIMENT "\n", f);
    for (size_t i = 0; i < N_ROWS; i++) {
        if (rows[i].unit[0] == '\0') continue;
        int found = 0;
        for (size_t u = 0; u < N_UNITS; u++) found |= strcmp(rows[i].unit, units[u].name) == 0;
        if (!found) {
            fprintf(stderr, "gen_model_description: unit '%s' of %s has no base-unit entry\n", rows[i].unit,
                    rows[i].name);
            fclose(f);
            return 1;
        }
    }
    if (write_variables(f) || write_structure(f)) {
        fclose(f);
        return 1;
    }
    fputs("</fmiModelDescription>\n", f);
    return fclose(f) == 0 ? 0 : 1;
}
