/* firmware_stub/main.py's argument parsing and start-up checks, with the same one-line errors. */
#include "fw_app.h"
#include "fw_contract.h"
#include "fw_toml.h"

#include <ctype.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The airframe's fields (mavhil.airframes.FIELDS, in its order), the vehicle file's table that
 * holds each and where each is in fw_airframe: the generated fw_contract.h. */
static const char *const SHIPPED[] = FW_VEHICLES;
static const char *const FIELD_NAMES[] = FW_AIRFRAME_FIELDS;
static const char *const FIELD_TABLES[] = FW_AIRFRAME_TABLES;
static const size_t FIELD_OFFSETS[] = FW_AIRFRAME_OFFSETS;
#define N_FIELDS ((int)(sizeof FIELD_NAMES / sizeof FIELD_NAMES[0]))
/* every member of fw_airframe is a field mavhil.airframes names (a negative size otherwise) */
typedef char fw_every_member_is_a_field[sizeof(fw_airframe) == N_FIELDS * sizeof(float) ? 1 : -1];
/* the whole of a file read (FW_FILE_CAP - 1 bytes) fits fw_toml */
typedef char fw_toml_reads_a_whole_file[FW_FILE_CAP <= FW_TOML_CAP ? 1 : -1];
static const char *const KNOWN_KEYS[] = FW_KNOWN_KEYS;
static const char *const KNOWN_TABLES[] = FW_KNOWN_TABLES;
#define N_KNOWN ((int)(sizeof KNOWN_KEYS / sizeof KNOWN_KEYS[0]))

/* fw_airframe's field k (FIELD_NAMES' order) */
static float *field_of(fw_airframe *af, int k)
{
    return (float *)(void *)((char *)af + FIELD_OFFSETS[k]);
}

/* Whether pil-fw knows key (name[0, len)) in table (mavhil.airframes.KNOWN). */
static int knows_key(const char *table, const char *name, int len)
{
    for (int i = 0; i < N_KNOWN; i++)
        if (strcmp(KNOWN_TABLES[i], table) == 0 && strlen(KNOWN_KEYS[i]) == (size_t)len &&
            memcmp(KNOWN_KEYS[i], name, (size_t)len) == 0)
            return 1;
    return 0;
}

/* mavhil.airframes' refusal of an unknown key, with the keys known in its table. */
static void unknown_key_error(const char *path, const char *table, const char *name, int len,
                              char *err, int err_len)
{
    char known[160] = "";
    for (int i = 0; i < N_KNOWN; i++)
        if (strcmp(KNOWN_TABLES[i], table) == 0) {
            if (*known)
                strncat(known, ", ", sizeof known - strlen(known) - 1);
            strncat(known, KNOWN_KEYS[i], sizeof known - strlen(known) - 1);
        }
    snprintf(err, (size_t)err_len, "%.700s: %s.%.*s: unknown key (known here: %s)", path, table,
             len, name, known);
}

static int parse_float(const char *text, float *out)
{
    char *end;
    double v;
    if (!*text)
        return -1;
    v = strtod(text, &end);
    while (isspace((unsigned char)*end))
        end++;
    if (*end)
        return -1;
    *out = (float)v;
    return 0;
}

static int parse_long(const char *text, long *out)
{
    char *end;
    if (!*text)
        return -1;
    *out = strtol(text, &end, 10);
    return *end ? -1 : 0;
}

static char *trim(char *s)
{
    char *e;
    while (isspace((unsigned char)*s))
        s++;
    e = s + strlen(s);
    while (e > s && isspace((unsigned char)e[-1]))
        *--e = 0;
    return s;
}

/* What a value that is not a number is called in a refusal (mavhil.airframes._NOT_NUMBERS). */
static const char *not_a_number(fw_toml_type type)
{
    switch (type) {
    case FW_TOML_STRING:
        return "a string";
    case FW_TOML_BOOLEAN:
        return "a boolean";
    case FW_TOML_DATETIME:
        return "a date-time";
    case FW_TOML_DATE:
        return "a date";
    case FW_TOML_TIME:
        return "a time";
    case FW_TOML_ARRAY:
        return "an array";
    case FW_TOML_TABLE:
        return "a table";
    default:
        return NULL;
    }
}

/* mavhil.airframes._number: the field at node as the autopilot flies it, a positive finite
 * number that float32 holds; 0, or FW_EXIT_CONFIG with mavhil.airframes' words. */
static int field_value(int node, const char *path, const char *table, int k, float *out,
                       char *err, int err_len)
{
    const char *what = not_a_number(fw_toml_type_of(node)), *must = "be a positive finite number";
    char repr[64];
    double v = 0.0;
    if (!what && fw_toml_number(node, &v, repr, sizeof repr) != 0)
        what = "an integer too large for a float";
    else if (!what && !(isfinite(v) && v > 0))
        what = repr;
    else if (!what && !(isfinite((float)v) && (float)v > 0)) {
        what = repr;
        must = "be within float32's range (pil-fw's numbers)";
    }
    if (what) {
        snprintf(err, (size_t)err_len, "%.700s: %s.%s must %s, got %s", path, table,
                 FIELD_NAMES[k], must, what);
        return FW_EXIT_CONFIG;
    }
    *out = (float)v;
    return 0;
}

/* The airframe of a TOML file as mavhil.airframes.load reads it, read by tomllib's parser in C
 * (fw_toml.c): its [airframe] table if it has one (a table: a header's, an inline one or one of
 * dotted keys), else a vehicle file's tables that hold the fields (FW_AIRFRAME_TABLES). Refused
 * in load's order: not TOML, neither, an unknown key of a table read (in the file's order), a
 * field missing, a field's value (in the fields' order). */
static int airframe_from_toml(char *text, int len, const char *path, fw_airframe *af, char *err,
                              int err_len)
{
    char why[FW_ERR_LEN], missing[160] = "";
    const char *tables[N_FIELDS];
    int holder[N_FIELDS], field[N_FIELDS], table, read_alone;
    int rc = fw_toml_parse(text, len, why, sizeof why);
    if (rc != FW_TOML_OK) {
        snprintf(err, (size_t)err_len, "%.700s: %s%s", path,
                 rc == FW_TOML_INVALID ? "is not valid TOML: " : "", why);
        return FW_EXIT_CONFIG;
    }
    table = fw_toml_get(FW_TOML_ROOT, "airframe");
    read_alone = table >= 0 && fw_toml_type_of(table) == FW_TOML_TABLE;
    for (int k = 0; k < N_FIELDS; k++) {
        tables[k] = read_alone ? "airframe" : FIELD_TABLES[k];
        holder[k] = fw_toml_get(FW_TOML_ROOT, tables[k]);
        if (holder[k] < 0 || fw_toml_type_of(holder[k]) != FW_TOML_TABLE) {
            char names[96] = "";
            for (int i = 0; i < N_FIELDS; i++) {
                int first = 1;
                for (int j = 0; j < i; j++)
                    first &= strcmp(FIELD_TABLES[j], FIELD_TABLES[i]) != 0;
                if (first) {
                    if (*names)
                        strncat(names, " and ", sizeof names - strlen(names) - 1);
                    strncat(names, "[", sizeof names - strlen(names) - 1);
                    strncat(names, FIELD_TABLES[i], sizeof names - strlen(names) - 1);
                    strncat(names, "]", sizeof names - strlen(names) - 1);
                }
            }
            snprintf(err, (size_t)err_len, "%.700s: neither an [airframe] table nor a vehicle's "
                     "%s", path, names);
            return FW_EXIT_CONFIG;
        }
    }
    for (int t = fw_toml_next(FW_TOML_ROOT, -1); t >= 0; t = fw_toml_next(FW_TOML_ROOT, t)) {
        const char *name = NULL;
        for (int k = 0; k < N_FIELDS && !name; k++)
            name = holder[k] == t ? tables[k] : NULL;
        for (int key = name ? fw_toml_next(t, -1) : -1; key >= 0; key = fw_toml_next(t, key)) {
            int n;
            const char *text_of_key = fw_toml_key(key, &n);
            if (!knows_key(name, text_of_key, n)) {
                unknown_key_error(path, name, text_of_key, n, err, err_len);
                return FW_EXIT_CONFIG;
            }
        }
    }
    for (int k = 0; k < N_FIELDS; k++)
        if ((field[k] = fw_toml_get(holder[k], FIELD_NAMES[k])) < 0) {
            if (*missing)
                strncat(missing, ", ", sizeof missing - strlen(missing) - 1);
            strncat(missing, tables[k], sizeof missing - strlen(missing) - 1);
            strncat(missing, ".", sizeof missing - strlen(missing) - 1);
            strncat(missing, FIELD_NAMES[k], sizeof missing - strlen(missing) - 1);
        }
    if (*missing) {
        snprintf(err, (size_t)err_len, "%.700s: the %s has no %s", path,
                 read_alone ? "airframe" : "vehicle", missing);
        return FW_EXIT_CONFIG;
    }
    for (int k = 0; k < N_FIELDS; k++)
        if ((rc = field_value(field[k], path, tables[k], k, field_of(af, k), err, err_len)))
            return rc;
    return 0;
}

/* The airframe named on the command line (mavhil.airframes.load): a file, else a vehicle
 * shipped with the bench by its name. */
static int read_airframe(const char *name, fw_read_file read_file, char *file, int cap,
                         fw_airframe *af, char *err, int err_len)
{
    static char shipped_path[512];
    char why[FW_ERR_LEN];
    const char *path = name;
    int n = read_file(name, file, cap, why, sizeof why);
    for (int i = 0; n < 0 && i < FW_N_VEHICLES; i++)
        if (strcmp(name, SHIPPED[i]) == 0) {
            snprintf(shipped_path, sizeof shipped_path, "%s/%s.toml", FW_VEHICLES_DIR, name);
            path = shipped_path;
            n = read_file(path, file, cap, why, sizeof why);
            if (n < 0) {
                snprintf(err, (size_t)err_len, "%.700s: cannot be read: %.100s", path, why);
                return FW_EXIT_CONFIG;
            }
        }
    if (n < 0) {
        char list[128] = "";
        for (int i = 0; i < FW_N_VEHICLES; i++) {
            if (i)
                strncat(list, ", ", sizeof list - strlen(list) - 1);
            strncat(list, SHIPPED[i], sizeof list - strlen(list) - 1);
        }
        snprintf(err, (size_t)err_len, "--airframe: no file '%.700s' and no vehicle of that "
                 "name (shipped: %s)", name, list);
        return FW_EXIT_CONFIG;
    }
    if (n >= cap - 1) {
        snprintf(err, (size_t)err_len, "%.700s: longer than the %d bytes pil-fw in C reads",
                 path, cap - 1);
        return FW_EXIT_CONFIG;
    }
    return airframe_from_toml(file, n, path, af, err, err_len);
}

/* 64 hexadecimal digits, whitespace ignored (mavhil/signing.py's load_key). */
static int key_from_text(const char *text, const char *path, uint8_t key[32], char *err,
                         int err_len)
{
    int n = 0, hi = -1;
    for (const char *p = text; *p; p++) {
        int v;
        if (isspace((unsigned char)*p))
            continue;
        if (!isxdigit((unsigned char)*p) || n >= 32)
            goto bad;
        v = isdigit((unsigned char)*p) ? *p - '0' : (tolower((unsigned char)*p) - 'a' + 10);
        if (hi < 0) {
            hi = v;
        } else {
            key[n++] = (uint8_t)(hi << 4 | v);
            hi = -1;
        }
    }
    if (n == 32 && hi < 0)
        return 0;
bad:
    snprintf(err, (size_t)err_len,
             "signing key file %s must hold 32 bytes as 64 hexadecimal digits", path);
    return FW_EXIT_CONFIG;
}

static int choices(const char *flag, const char *value, const char *const *allowed, char *err,
                   int err_len)
{
    char list[128] = "";
    for (int i = 0; allowed[i]; i++) {
        if (strcmp(value, allowed[i]) == 0)
            return 0;
        if (i)
            strncat(list, ", ", sizeof list - strlen(list) - 1);
        strncat(list, allowed[i], sizeof list - strlen(list) - 1);
    }
    snprintf(err, (size_t)err_len, "argument %s: invalid choice: '%s' (choose from %s)", flag,
             value, list);
    return FW_EXIT_CONFIG;
}

int fw_app_configure(fw_app_args *a, int argc, char **argv, const char *const *links,
                     fw_read_file read_file, char *err, int err_len)
{
    static char file[FW_FILE_CAP];
    const char *fcs_names[8] = {0};
    char why[FW_ERR_LEN];
    int rc;
    memset(a, 0, sizeof *a);
    a->link = links[0];
    a->bind = "127.0.0.1";
    a->port = 14560;
    a->baud = 921600;
    a->controller = "fcs1";
    a->rate = 25.0f;
    a->idle_timeout = 10.0f;
    a->internals = 1;
    a->airframe_file = FW_DEFAULT_VEHICLE;
    for (int i = 0; i < fw_fcs_count() && i < 7; i++)
        fcs_names[i] = fw_fcs_at(i)->name;
    for (int i = 1; i < argc; i++) {
        const char *flag = argv[i], *value = NULL, *eq = strchr(flag, '=');
        char name[32];
        if (strcmp(flag, "--no-internals") == 0) {
            a->internals = 0;
            continue;
        }
        if (strcmp(flag, "--check-config") == 0) {
            a->check_config = 1;
            continue;
        }
        if (strncmp(flag, "--", 2) != 0 || (eq && (size_t)(eq - flag) >= sizeof name)) {
            snprintf(err, (size_t)err_len, "unrecognized arguments: %s", flag);
            return FW_EXIT_CONFIG;
        }
        if (eq) {
            memcpy(name, flag, (size_t)(eq - flag));
            name[eq - flag] = 0;
            value = eq + 1;
        } else {
            snprintf(name, sizeof name, "%s", flag);
            if (i + 1 >= argc) {
                snprintf(err, (size_t)err_len, "argument %s: expected one argument", name);
                return FW_EXIT_CONFIG;
            }
            value = argv[++i];
        }
        if (strcmp(name, "--link") == 0) {
            if ((rc = choices(name, value, links, err, err_len)))
                return rc;
            a->link = value;
        } else if (strcmp(name, "--bind") == 0) {
            a->bind = value;
        } else if (strcmp(name, "--port") == 0 || strcmp(name, "--baud") == 0) {
            long *dst = name[2] == 'p' ? &a->port : &a->baud;
            if (parse_long(value, dst)) {
                snprintf(err, (size_t)err_len, "argument %s: invalid int value: '%s'", name,
                         value);
                return FW_EXIT_CONFIG;
            }
        } else if (strcmp(name, "--device") == 0) {
            a->device = value;
        } else if (strcmp(name, "--controller") == 0) {
            if ((rc = choices(name, value, fcs_names, err, err_len)))
                return rc;
            a->controller = value;
        } else if (strcmp(name, "--param-set") == 0) {
            size_t n = strlen(value);
            if (n >= 5 && strcmp(value + n - 5, ".toml") == 0) { /* paramfile.is_file_name */
                snprintf(err, (size_t)err_len, "--param-set %.700s: pil-fw in C takes a set's "
                         "name, not a parameter-set file; pil-run reads the file and starts it "
                         "with the file's controller, base set and values (--controller, "
                         "--param-set BASE, --param NAME=VALUE)", value);
                return FW_EXIT_CONFIG;
            }
            a->param_set = value;
        } else if (strcmp(name, "--param") == 0) {
            const char *sep = strchr(value, '=');
            char key[64];
            size_t klen = sep ? (size_t)(sep - value) : 0;
            if (!sep) {
                snprintf(err, (size_t)err_len, "argument --param: expected NAME=VALUE, got '%s'",
                         value);
                return FW_EXIT_CONFIG;
            }
            snprintf(key, sizeof key, "%.*s", (int)(klen < 63 ? klen : 63), value);
            if (a->n_overrides >= FW_MAX_PARAMS || strlen(trim(key)) > FW_NAME_LEN) {
                snprintf(err, (size_t)err_len, "argument --param: %s: no such parameter", key);
                return FW_EXIT_CONFIG;
            }
            if (parse_float(sep + 1, &a->override_values[a->n_overrides])) {
                snprintf(err, (size_t)err_len, "argument --param: %s: value '%s' is not a number",
                         trim(key), sep + 1);
                return FW_EXIT_CONFIG;
            }
            snprintf(a->override_text[a->n_overrides], FW_NAME_LEN + 1, "%s", trim(key));
            a->override_names[a->n_overrides] = a->override_text[a->n_overrides];
            a->n_overrides++;
        } else if (strcmp(name, "--airframe") == 0) {
            a->airframe_file = value;
        } else if (strcmp(name, "--rate") == 0 || strcmp(name, "--idle-timeout") == 0) {
            float *dst = name[2] == 'r' ? &a->rate : &a->idle_timeout;
            if (parse_float(value, dst)) {
                snprintf(err, (size_t)err_len, "argument %s: invalid float value: '%s'", name,
                         value);
                return FW_EXIT_CONFIG;
            }
        } else if (strcmp(name, "--signing-key") == 0) {
            a->signing_key_file = value;
        } else {
            snprintf(err, (size_t)err_len, "unrecognized arguments: %s", flag);
            return FW_EXIT_CONFIG;
        }
    }
    if ((rc = read_airframe(a->airframe_file, read_file, file, (int)sizeof file, &a->airframe,
                            err, err_len)))
        return rc;
    if (!(a->rate >= 1.0f && a->rate <= 2000.0f)) {
        snprintf(err, (size_t)err_len, "--rate must be between 1 and 2000 Hz, got %g",
                 (double)a->rate);
        return FW_EXIT_CONFIG;
    }
    if (a->signing_key_file) {
        if (read_file(a->signing_key_file, file, sizeof file, why, sizeof why) < 0) {
            snprintf(err, (size_t)err_len, "cannot read signing key file %s: %s",
                     a->signing_key_file, why);
            return FW_EXIT_CONFIG;
        }
        if ((rc = key_from_text(file, a->signing_key_file, a->key, err, err_len)))
            return rc;
        a->has_key = 1;
    }
    if (fw_core_init(fw_core_instance(), &a->airframe, a->controller, 1.0f / a->rate,
                     a->param_set, a->n_overrides, a->override_names, a->override_values, err,
                     err_len) != 0)
        return FW_EXIT_CONFIG;
    return 0;
}

/* v in the fewest significant digits that read back as v in float32, written as a TOML float
 * (1100.0, not 1.1e+03) */
static void float32_text(float v, char *out, size_t len)
{
    int precision = 1;
    for (; precision < 9; precision++) {
        snprintf(out, len, "%.*g", precision, (double)v);
        if ((float)strtod(out, NULL) == v)
            break;
    }
    snprintf(out, len, "%.*g", precision, (double)v);
    if (strchr(out, 'e') && fabsf(v) >= 1.0f && fabsf(v) < 1e9f) {
        char whole[16];
        int digits = snprintf(whole, sizeof whole, "%.0f", (double)fabsf(v));
        if (digits >= precision)
            snprintf(out, len, "%.*g", digits, (double)v);
    }
    if (!strpbrk(out, ".eni") && strlen(out) + 2 < len)
        strcat(out, ".0");
}

int fw_app_airframe_text(const fw_airframe *af, char *out, int out_len)
{
    int n = snprintf(out, (size_t)out_len, "[airframe]\n");
    for (int k = 0; k < N_FIELDS && n < out_len; k++) {
        char digits[32];
        float32_text(*field_of((fw_airframe *)(void *)af, k), digits, sizeof digits);
        n += snprintf(out + n, (size_t)(out_len - n), "%s = %s\n", FIELD_NAMES[k], digits);
    }
    return n < out_len ? n : out_len - 1;
}

void fw_app_endpoint_config(const fw_app_args *a, const char *impl, uint64_t signing_timestamp,
                            const fw_counter *counter, fw_endpoint_config *cfg)
{
    const fw_fcs *fcs = fw_core_fcs(fw_core_instance());
    memset(cfg, 0, sizeof *cfg);
    cfg->core = fw_core_instance();
    cfg->controller = fcs->name;
    cfg->param_set = a->param_set ? a->param_set : fcs->set_names[fcs->default_set];
    cfg->rate_hz = a->rate;
    cfg->impl = impl;
    cfg->internals = a->internals;
    cfg->signing_key = a->has_key ? a->key : NULL;
    cfg->signing_timestamp = signing_timestamp;
    cfg->counter = counter;
}
