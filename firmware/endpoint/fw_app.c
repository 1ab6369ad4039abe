/* firmware_stub/main.py's argument parsing and start-up checks, with the same one-line errors. */
#include "fw_app.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *AIRFRAME_KEYS[] = {"mass", "arm", "jxx", "jyy", "jzz", "g", "ct", "cd",
                                      "omega_max"};
#define N_AIRFRAME ((int)(sizeof AIRFRAME_KEYS / sizeof AIRFRAME_KEYS[0]))

static int fail(char *err, int err_len, const char *text)
{
    snprintf(err, (size_t)err_len, "%s", text);
    return FW_EXIT_CONFIG;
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

/* The [airframe] table of a TOML file: key = number lines (firmware_stub/airframe.py). Other
 * tables are skipped; a line of [airframe] that is not key = value is refused. */
static int airframe_from_toml(char *text, const char *path, fw_airframe *af, char *err,
                              int err_len)
{
    float vals[N_AIRFRAME];
    int seen[N_AIRFRAME] = {0}, in_table = 0, line_no = 0;
    char *line = text;
    while (line && *line) {
        char *next = strchr(line, '\n'), *eq, *key, *value, *hash;
        if (next)
            *next++ = 0;
        line_no++;
        hash = strchr(line, '#');
        if (hash)
            *hash = 0;
        line = trim(line);
        if (*line == '[') {
            in_table = strcmp(line, "[airframe]") == 0;
        } else if (*line && in_table) {
            eq = strchr(line, '=');
            if (!eq) {
                snprintf(err, (size_t)err_len, "%s: line %d of [airframe] is not key = value",
                         path, line_no);
                return FW_EXIT_CONFIG;
            }
            *eq = 0;
            key = trim(line);
            value = trim(eq + 1);
            for (int k = 0; k < N_AIRFRAME; k++) {
                if (strcmp(key, AIRFRAME_KEYS[k]) != 0)
                    continue;
                if (parse_float(value, &vals[k]) || !isfinite(vals[k]) || vals[k] <= 0.0f) {
                    snprintf(err, (size_t)err_len,
                             "airframe.%s must be a positive finite number, got '%s'", key, value);
                    return FW_EXIT_CONFIG;
                }
                seen[k] = 1;
            }
        }
        line = next;
    }
    {
        char missing[128] = "";
        for (int k = 0; k < N_AIRFRAME; k++)
            if (!seen[k]) {
                if (*missing)
                    strncat(missing, ", ", sizeof missing - strlen(missing) - 1);
                strncat(missing, AIRFRAME_KEYS[k], sizeof missing - strlen(missing) - 1);
            }
        if (*missing) {
            snprintf(err, (size_t)err_len, "airframe is missing %s", missing);
            return FW_EXIT_CONFIG;
        }
    }
    af->mass = vals[0];
    af->arm = vals[1];
    af->jxx = vals[2];
    af->jyy = vals[3];
    af->jzz = vals[4];
    af->g = vals[5];
    af->ct = vals[6];
    af->cd = vals[7];
    af->omega_max = vals[8];
    return 0;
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
    for (int i = 0; i < fw_fcs_count() && i < 7; i++)
        fcs_names[i] = fw_fcs_at(i)->name;
    for (int i = 1; i < argc; i++) {
        const char *flag = argv[i], *value = NULL, *eq = strchr(flag, '=');
        char name[32];
        if (strcmp(flag, "--no-internals") == 0) {
            a->internals = 0;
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
    if (!a->airframe_file)
        return fail(err, err_len, "the following arguments are required: --airframe");
    if (read_file(a->airframe_file, file, sizeof file, why, sizeof why) < 0) {
        snprintf(err, (size_t)err_len, "cannot read %s: %s", a->airframe_file, why);
        return FW_EXIT_CONFIG;
    }
    if ((rc = airframe_from_toml(file, a->airframe_file, &a->airframe, err, err_len)))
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
