/* tomllib's parser in C (fw_toml.h). The parse functions below are those of
 * Lib/tomllib/_parser.py of their names (create_dict_rule, key_value_rule, parse_value, ...),
 * statement for statement, with the same error words at the same position; the document's dict
 * (NestedDict: d_nest is its get_or_create_nest) and its flags (Flags: f_is, f_set,
 * f_unset_all) are trees of nodes kept in two arrays, and _re.py's expressions are match_*. */
#include "fw_toml.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define DETACHED (-2) /* a node no table holds: an inline table being read, unset flags */
#define LOCAL (-3)    /* the root of an inline table's own flags */
#define NONE (-1)     /* no character: past the end of the document */
#define FROZEN 1      /* Flags.FROZEN: an inline table or array, immutable */
#define EXPLICIT 2    /* Flags.EXPLICIT_NEST: a table declared, or made by a dotted key */

/* A key or value of the document (NestedDict): a table's, or an element of an array of tables. */
typedef struct {
    int16_t parent;        /* FW_TOML_ROOT, a node, or DETACHED */
    uint8_t type;          /* fw_toml_type */
    uint8_t element;       /* an array's element (has no name) */
    uint16_t name, len;    /* the key, in names[] */
    uint16_t at;           /* where its value's text starts */
} node;

/* A key's flags (Flags): set on a path of key parts, as tomllib's, without array indices. */
typedef struct {
    int16_t parent; /* FW_TOML_ROOT (the document's flags), a flag node, LOCAL, DETACHED */
    uint8_t flags, recursive;
    uint16_t name, len;
} flag_node;

typedef struct {
    uint16_t name, len;
} part; /* a key part, in names[] */

typedef struct {
    int type;
    int node; /* an inline table's node (not yet in a table), else -1 */
    int at;
} value;

static node nodes[FW_TOML_NODES];
static flag_node flagged[FW_TOML_NODES];
static union {
    part parts[FW_TOML_NODES];    /* reading: the current header's key, then the keys read */
    char digits[FW_TOML_CAP + 1]; /* then: a number's text without its underscores */
} scratch;
#define parts scratch.parts
static int16_t pending[FW_TOML_NODES];
static char names[FW_TOML_CAP];
static int n_nodes, n_flagged, n_parts, n_header, n_pending, n_names;
static const char *src;
static int src_len, status, error_len;
static char *error;

static const char TOO_MANY[] = "holds more keys and tables than pil-fw in C keeps (1024)";

/* ---- errors ------------------------------------------------------------------------------ */

typedef struct {
    char *p;
    int n, cap;
} text;

static void put(text *t, const char *s, int n)
{
    while (n-- > 0 && t->n < t->cap - 1)
        t->p[t->n++] = *s++;
    t->p[t->n] = 0;
}

static void puts_(text *t, const char *s)
{
    put(t, s, (int)strlen(s));
}

static int utf8_char(const char *s, int n, uint32_t *cp)
{
    const unsigned char *u = (const unsigned char *)s;
    int k = u[0] < 0x80 ? 1 : u[0] < 0xE0 ? 2 : u[0] < 0xF0 ? 3 : 4;
    if (k > n)
        k = n;
    *cp = k == 1 ? u[0] : (uint32_t)(u[0] & (0x7F >> k));
    for (int i = 1; i < k; i++)
        *cp = *cp << 6 | (u[i] & 0x3Fu);
    return k;
}

/* str.isprintable() beyond ASCII, from Unicode's categories C*, Z* but the space: the ranges a
 * key may hold that Python escapes (unassigned code points are left printable). */
static int printable(uint32_t c)
{
    static const uint32_t escaped[][2] = {
        {0x80, 0xA0}, {0xAD, 0xAD}, {0x600, 0x605}, {0x61C, 0x61C}, {0x6DD, 0x6DD},
        {0x70F, 0x70F}, {0x1680, 0x1680}, {0x180E, 0x180E}, {0x2000, 0x200F},
        {0x2028, 0x202F}, {0x205F, 0x206F}, {0x3000, 0x3000},
        {0xD800, 0xF8FF}, {0xFDD0, 0xFDEF}, {0xFEFF, 0xFEFF}, {0xFFF9, 0xFFFB},
        {0xFFFE, 0xFFFF}, {0xE0001, 0xE0001}, {0xE0020, 0xE007F}, {0xF0000, 0x10FFFF}};
    for (size_t i = 0; i < sizeof escaped / sizeof escaped[0]; i++)
        if (c >= escaped[i][0] && c <= escaped[i][1])
            return 0;
    return (c & 0xFFFE) != 0xFFFE;
}

/* Python's repr() of the str s[0, n) (UTF-8) */
static void repr(text *t, const char *s, int n)
{
    char quote = memchr(s, '\'', (size_t)n) && !memchr(s, '"', (size_t)n) ? '"' : '\'', esc[12];
    put(t, &quote, 1);
    for (int i = 0; i < n;) {
        uint32_t c;
        int k = utf8_char(s + i, n - i, &c);
        if (c == (uint32_t)quote || c == '\\')
            snprintf(esc, sizeof esc, "\\%c", (char)c);
        else if (c == '\t' || c == '\n' || c == '\r')
            snprintf(esc, sizeof esc, "\\%c", c == '\t' ? 't' : c == '\n' ? 'n' : 'r');
        else if (c < 0x20 || c == 0x7F || (c >= 0x80 && c <= 0xFF && !printable(c)))
            snprintf(esc, sizeof esc, "\\x%02x", (unsigned)c);
        else if (c >= 0x80 && !printable(c))
            snprintf(esc, sizeof esc, c <= 0xFFFF ? "\\u%04x" : "\\U%08x", (unsigned)c);
        else
            snprintf(esc, sizeof esc, "%.*s", k, s + i);
        puts_(t, esc);
        i += k;
    }
    put(t, &quote, 1);
}

/* repr() of a key (a tuple of str) */
static const char *key_repr(const part *key, int n)
{
    static char buf[160];
    text t = {buf, 0, sizeof buf};
    puts_(&t, "(");
    for (int i = 0; i < n; i++) {
        if (i)
            puts_(&t, ", ");
        repr(&t, names + key[i].name, key[i].len);
    }
    puts_(&t, n == 1 ? ",)" : ")");
    return buf;
}

static const char *str_repr(const char *s, int n)
{
    static char buf[160];
    text t = {buf, 0, sizeof buf};
    repr(&t, s, n);
    return buf;
}

/* suffixed_err: the message, and where (tomllib counts characters, not bytes) */
static int fail(int pos, const char *fmt, ...)
{
    char msg[200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (pos >= src_len) {
        snprintf(error, (size_t)error_len, "%s (at end of document)", msg);
    } else {
        int line = 1, start = 0, column = 1;
        for (int i = 0; i < pos; i++)
            if (src[i] == '\n') {
                line++;
                start = i + 1;
            }
        for (int i = start; i < pos; i++)
            column += ((unsigned char)src[i] & 0xC0) != 0x80;
        snprintf(error, (size_t)error_len, "%s (at line %d, column %d)", msg, line, column);
    }
    status = FW_TOML_INVALID;
    return -1;
}

static int too_big(const char *what)
{
    snprintf(error, (size_t)error_len, "%s", what);
    status = FW_TOML_TOO_BIG;
    return -1;
}

/* ---- the document: NestedDict ------------------------------------------------------------- */

static int same(uint16_t name, uint16_t len, const part *p)
{
    return len == p->len && memcmp(names + name, names + p->name, len) == 0;
}

static int d_child(int table, const part *key)
{
    for (int i = 0; i < n_nodes; i++)
        if (nodes[i].parent == table && !nodes[i].element && same(nodes[i].name, nodes[i].len, key))
            return i;
    return -1;
}

static int d_new(int parent, const part *key, int type, int at)
{
    node *d;
    if (n_nodes >= FW_TOML_NODES)
        return too_big(TOO_MANY);
    d = &nodes[n_nodes];
    d->parent = (int16_t)parent;
    d->type = (uint8_t)type;
    d->element = key == NULL && parent >= 0; /* an inline table is named when put in a table */
    d->name = key ? key->name : 0;
    d->len = key ? key->len : 0;
    d->at = (uint16_t)at;
    return n_nodes++;
}

static int d_last(int array)
{
    for (int i = n_nodes - 1; i >= 0; i--)
        if (nodes[i].parent == array)
            return i;
    return -1;
}

/* get_or_create_nest: 0 with the table in *out, 1 for tomllib's KeyError, -1 too big */
static int d_nest(int root, const part *key, int n, int access_lists, int *out)
{
    int cont = root;
    for (int i = 0; i < n; i++) {
        int c = d_child(cont, &key[i]);
        if (c < 0 && (c = d_new(cont, &key[i], FW_TOML_TABLE, 0)) < 0)
            return -1;
        cont = c;
        if (access_lists && nodes[cont].type == FW_TOML_ARRAY && (cont = d_last(cont)) < 0)
            return 1; /* a literal array's last element, not kept: never reached, see FROZEN */
        if (nodes[cont].type != FW_TOML_TABLE)
            return 1;
    }
    *out = cont;
    return 0;
}

/* nest[key] = value */
static int d_put(const value *v, int table, const part *key)
{
    if (v->node >= 0) {
        nodes[v->node].parent = (int16_t)table;
        nodes[v->node].name = key->name;
        nodes[v->node].len = key->len;
        return 0;
    }
    return d_new(table, key, v->type, v->at) < 0 ? -1 : 0;
}

/* ---- its flags: Flags --------------------------------------------------------------------- */

static int f_child(int parent, const part *key)
{
    for (int i = 0; i < n_flagged; i++)
        if (flagged[i].parent == parent && same(flagged[i].name, flagged[i].len, key))
            return i;
    return -1;
}

static int f_new(int parent, const part *key)
{
    flag_node *f;
    if (n_flagged >= FW_TOML_NODES)
        return too_big(TOO_MANY);
    f = &flagged[n_flagged];
    f->parent = (int16_t)parent;
    f->flags = f->recursive = 0;
    f->name = key ? key->name : 0;
    f->len = key ? key->len : 0;
    return n_flagged++;
}

/* the node of key's flags, made with its path if missing (Flags.set's walk) */
static int f_path(int root, const part *key, int n)
{
    int cont = root;
    for (int i = 0; i < n; i++) {
        int c = f_child(cont, &key[i]);
        if (c < 0 && (c = f_new(cont, &key[i])) < 0)
            return -1;
        cont = c;
    }
    return cont;
}

static int f_set(int root, const part *key, int n, int flag, int recursive)
{
    int f = f_path(root, key, n);
    if (f < 0)
        return -1;
    if (recursive)
        flagged[f].recursive |= (uint8_t)flag;
    else
        flagged[f].flags |= (uint8_t)flag;
    return 0;
}

static int f_is(int root, const part *key, int n, int flag)
{
    int cont = root, c;
    if (n == 0)
        return 0; /* the document's root has no flags */
    for (int i = 0; i < n - 1; i++) {
        if ((c = f_child(cont, &key[i])) < 0)
            return 0;
        if (flagged[c].recursive & flag)
            return 1;
        cont = c;
    }
    c = f_child(cont, &key[n - 1]);
    return c >= 0 && ((flagged[c].flags | flagged[c].recursive) & flag);
}

static void f_unset_all(int root, const part *key, int n)
{
    int cont = root, c;
    for (int i = 0; i < n - 1; i++)
        if ((cont = f_child(cont, &key[i])) < 0)
            return;
    if ((c = f_child(cont, &key[n - 1])) >= 0)
        flagged[c].parent = DETACHED;
}

/* add_pending(key, EXPLICIT_NEST): the node made now, flagged at finalize_pending (the same: a
 * flags node without flags is a missing one to every question asked of it) */
static int add_pending(const part *key, int n)
{
    int f = f_path(FW_TOML_ROOT, key, n);
    if (f < 0)
        return -1;
    for (int i = 0; i < n_pending; i++)
        if (pending[i] == f)
            return 0;
    if (n_pending >= FW_TOML_NODES)
        return too_big(TOO_MANY);
    pending[n_pending++] = (int16_t)f;
    return 0;
}

static void finalize_pending(void)
{
    for (int i = 0; i < n_pending; i++)
        flagged[pending[i]].flags |= EXPLICIT;
    n_pending = 0;
}

/* ---- characters ---------------------------------------------------------------------------- */

static int at(int pos)
{
    return pos < src_len ? (unsigned char)src[pos] : NONE;
}

static int starts(int pos, const char *s)
{
    int n = (int)strlen(s);
    return pos + n <= src_len && memcmp(src + pos, s, (size_t)n) == 0;
}

static int is_bare(int c)
{
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           c == '-' || c == '_';
}

static int is_digit(int c)
{
    return c >= '0' && c <= '9';
}

static int hex_value(int c)
{
    return is_digit(c) ? c - '0' : (c >= 'a' && c <= 'f') ? c - 'a' + 10
                                 : (c >= 'A' && c <= 'F') ? c - 'A' + 10 : -1;
}

/* ILLEGAL_BASIC_STR_CHARS (those of literal strings and comments too), and the multi-line ones */
static int illegal(int c, int multiline)
{
    return (c < 0x20 || c == 0x7F) && c != '\t' && !(multiline && c == '\n');
}

static int skip_ws(int pos)
{
    while (at(pos) == ' ' || at(pos) == '\t')
        pos++;
    return pos;
}

static int skip_ws_and_newlines(int pos)
{
    while (at(pos) == ' ' || at(pos) == '\t' || at(pos) == '\n')
        pos++;
    return pos;
}

static int char_fail(int pos, const char *words)
{
    return fail(pos, "%s %s", words, str_repr(src + pos, 1));
}

static int skip_until(int pos, const char *expect, int multiline, int error_on_eof)
{
    int n = (int)strlen(expect), found = src_len;
    for (int i = pos; i + n <= src_len; i++)
        if (memcmp(src + i, expect, (size_t)n) == 0) {
            found = i;
            break;
        }
    if (found == src_len && error_on_eof)
        return fail(found, "Expected %s", str_repr(expect, n));
    for (int i = pos; i < found; i++)
        if (illegal(at(i), multiline))
            return char_fail(i, "Found invalid character");
    return found;
}

static int skip_comment(int pos)
{
    return at(pos) == '#' ? skip_until(pos + 1, "\n", 0, 0) : pos;
}

static int skip_comments_and_array_ws(int pos)
{
    for (;;) {
        int before = pos;
        pos = skip_comment(skip_ws_and_newlines(pos));
        if (pos < 0 || pos == before)
            return pos;
    }
}

/* ---- strings ------------------------------------------------------------------------------- */

static int name_put(const char *s, int n)
{
    if (n_names + n > FW_TOML_CAP)
        return too_big(TOO_MANY);
    memcpy(names + n_names, s, (size_t)n);
    n_names += n;
    return 0;
}

static int parse_hex_char(int pos, int hex_len, int keep)
{
    uint32_t c = 0;
    char utf8[4];
    int n;
    for (int i = 0; i < hex_len; i++) {
        if (hex_value(at(pos + i)) < 0)
            return fail(pos, "Invalid hex value");
        c = c << 4 | (uint32_t)hex_value(at(pos + i));
    }
    pos += hex_len;
    if (!(c <= 0xD7FF || (c >= 0xE000 && c <= 0x10FFFF)))
        return fail(pos, "Escaped character is not a Unicode scalar value");
    if (!keep)
        return pos;
    if (c < 0x80) {
        utf8[0] = (char)c;
        n = 1;
    } else if (c < 0x800) {
        utf8[0] = (char)(0xC0 | c >> 6);
        utf8[1] = (char)(0x80 | (c & 0x3F));
        n = 2;
    } else if (c < 0x10000) {
        utf8[0] = (char)(0xE0 | c >> 12);
        utf8[1] = (char)(0x80 | (c >> 6 & 0x3F));
        utf8[2] = (char)(0x80 | (c & 0x3F));
        n = 3;
    } else {
        utf8[0] = (char)(0xF0 | c >> 18);
        utf8[1] = (char)(0x80 | (c >> 12 & 0x3F));
        utf8[2] = (char)(0x80 | (c >> 6 & 0x3F));
        utf8[3] = (char)(0x80 | (c & 0x3F));
        n = 4;
    }
    return name_put(utf8, n) < 0 ? -1 : pos;
}

static int parse_basic_str_escape(int pos, int multiline, int keep)
{
    static const char from[] = "btnf\"\\r", to[] = "\b\t\n\f\"\\\r";
    int e = at(pos + 1);
    const char *which;
    pos += 2;
    if (multiline && (e == ' ' || e == '\t' || e == '\n')) {
        if (e != '\n') {
            pos = skip_ws(pos);
            if (at(pos) == NONE)
                return pos;
            if (at(pos) != '\n')
                return fail(pos, "Unescaped '\\' in a string");
            pos++;
        }
        return skip_ws_and_newlines(pos);
    }
    if (e == 'u')
        return parse_hex_char(pos, 4, keep);
    if (e == 'U')
        return parse_hex_char(pos, 8, keep);
    which = e > 0 ? strchr(from, e) : NULL;
    if (!which)
        return fail(pos, "Unescaped '\\' in a string");
    return keep && name_put(&to[which - from], 1) < 0 ? -1 : pos;
}

/* keep: the string is a key, its value goes to names[] */
static int parse_basic_str(int pos, int multiline, int keep)
{
    int start = pos;
    for (;;) {
        int c = at(pos);
        if (c == NONE)
            return fail(pos, "Unterminated string");
        if (c == '"') {
            if (!multiline)
                return keep && name_put(src + start, pos - start) < 0 ? -1 : pos + 1;
            if (starts(pos, "\"\"\""))
                return pos + 3;
            pos++;
            continue;
        }
        if (c == '\\') {
            if (keep && name_put(src + start, pos - start) < 0)
                return -1;
            if ((pos = parse_basic_str_escape(pos, multiline, keep)) < 0)
                return -1;
            start = pos;
            continue;
        }
        if (illegal(c, multiline))
            return char_fail(pos, "Illegal character");
        pos++;
    }
}

static int parse_literal_str(int pos)
{
    int end = skip_until(pos + 1, "'", 0, 1);
    return end < 0 ? -1 : end + 1;
}

static int parse_multiline_str(int pos, int literal)
{
    char delim = literal ? '\'' : '"';
    pos += 3;
    if (at(pos) == '\n')
        pos++;
    if (literal) {
        int end = skip_until(pos, "'''", 1, 1);
        if (end < 0)
            return -1;
        pos = end + 3;
    } else if ((pos = parse_basic_str(pos, 1, 0)) < 0) {
        return -1;
    }
    if (at(pos) == delim) /* up to two more delimiters are the string's */
        pos += at(pos + 1) == delim ? 2 : 1;
    return pos;
}

/* ---- keys ------------------------------------------------------------------------------------ */

static int parse_key_part(int pos)
{
    int start = n_names, c = at(pos);
    if (is_bare(c)) {
        int from = pos;
        while (is_bare(at(pos)))
            pos++;
        if (name_put(src + from, pos - from) < 0)
            return -1;
    } else if (c == '\'') {
        int end = parse_literal_str(pos);
        if (end < 0 || name_put(src + pos + 1, end - pos - 2) < 0)
            return -1;
        pos = end;
    } else if (c == '"') {
        if ((pos = parse_basic_str(pos + 1, 0, 1)) < 0)
            return -1;
    } else {
        return fail(pos, "Invalid initial character for a key part");
    }
    if (n_parts >= FW_TOML_NODES)
        return too_big(TOO_MANY);
    parts[n_parts].name = (uint16_t)start;
    parts[n_parts++].len = (uint16_t)(n_names - start);
    return pos;
}

/* its parts pushed onto parts[] */
static int parse_key(int pos)
{
    if ((pos = parse_key_part(pos)) < 0)
        return -1;
    pos = skip_ws(pos);
    while (at(pos) == '.') {
        if ((pos = parse_key_part(skip_ws(pos + 1))) < 0)
            return -1;
        pos = skip_ws(pos);
    }
    return pos;
}

/* ---- values ---------------------------------------------------------------------------------- */

/* _TIME_RE_STR: ([01][0-9]|2[0-3]):([0-5][0-9]):([0-5][0-9])(?:\.([0-9]{1,6})[0-9]*)? */
static int match_time(int pos)
{
    int h = at(pos), m = at(pos + 3), s = at(pos + 6);
    if (!(((h == '0' || h == '1') && is_digit(at(pos + 1))) ||
          (h == '2' && at(pos + 1) >= '0' && at(pos + 1) <= '3')))
        return -1;
    if (at(pos + 2) != ':' || !(m >= '0' && m <= '5') || !is_digit(at(pos + 4)) ||
        at(pos + 5) != ':' || !(s >= '0' && s <= '5') || !is_digit(at(pos + 7)))
        return -1;
    pos += 8;
    if (at(pos) == '.' && is_digit(at(pos + 1)))
        for (pos += 2; is_digit(at(pos)); pos++)
            ;
    return pos;
}

static int two_digits(int pos)
{
    return (at(pos) - '0') * 10 + at(pos + 1) - '0';
}

/* RE_DATETIME: a date (FW_TOML_DATE), with a time and an offset (FW_TOML_DATETIME) */
static int match_datetime(int pos, int *type)
{
    int mo = at(pos + 5), d = at(pos + 8), end, t;
    for (int i = 0; i < 4; i++)
        if (!is_digit(at(pos + i)))
            return -1;
    if (at(pos + 4) != '-' || at(pos + 7) != '-' || !is_digit(at(pos + 6)) ||
        !is_digit(at(pos + 9)))
        return -1;
    if (!((mo == '0' && at(pos + 6) != '0') || (mo == '1' && at(pos + 6) <= '2')))
        return -1;
    if (!((d == '0' && at(pos + 9) != '0') || d == '1' || d == '2' ||
          (d == '3' && at(pos + 9) <= '1')))
        return -1;
    end = pos + 10;
    *type = FW_TOML_DATE;
    if ((at(end) == 'T' || at(end) == 't' || at(end) == ' ') && (t = match_time(end + 1)) >= 0) {
        int sign = at(t), oh = at(t + 1), om = at(t + 4);
        end = t;
        *type = FW_TOML_DATETIME;
        if (sign == 'Z' || sign == 'z')
            end++;
        else if ((sign == '+' || sign == '-') &&
                 (((oh == '0' || oh == '1') && is_digit(at(t + 2))) ||
                  (oh == '2' && at(t + 2) >= '0' && at(t + 2) <= '3')) &&
                 at(t + 3) == ':' && om >= '0' && om <= '5' && is_digit(at(t + 5)))
            end += 6;
    }
    return end;
}

/* datetime.date's check of the matched date (match_to_datetime's ValueError) */
static int valid_date(int pos)
{
    static const int days[] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    int year = two_digits(pos) * 100 + two_digits(pos + 2), month = two_digits(pos + 5),
        day = two_digits(pos + 8);
    int leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    return year >= 1 && day <= days[month - 1] + (month == 2 && leap);
}

static int digits_after(int pos, int (*digit)(int))
{
    for (;;) {
        if (digit(at(pos)))
            pos++;
        else if (at(pos) == '_' && digit(at(pos + 1)))
            pos += 2;
        else
            return pos;
    }
}

static int is_hex(int c)
{
    return hex_value(c) >= 0;
}

static int is_octal(int c)
{
    return c >= '0' && c <= '7';
}

static int is_binary(int c)
{
    return c == '0' || c == '1';
}

/* RE_NUMBER: its end, -1 if it does not match; *is_float: the float part matched */
static int match_number(int pos, int *is_float)
{
    int p = pos, q;
    *is_float = 0;
    if (at(p) == '0') {
        int (*digit)(int) = at(p + 1) == 'x' ? is_hex : at(p + 1) == 'o' ? is_octal
                                              : at(p + 1) == 'b' ? is_binary : NULL;
        if (digit && digit(at(p + 2)))
            return digits_after(p + 3, digit);
    }
    if (at(p) == '+' || at(p) == '-')
        p++;
    if (at(p) == '0')
        p++;
    else if (at(p) >= '1' && at(p) <= '9')
        p = digits_after(p + 1, is_digit);
    else
        return -1;
    q = p;
    if (at(q) == '.' && is_digit(at(q + 1)))
        q = digits_after(q + 2, is_digit);
    if (at(q) == 'e' || at(q) == 'E') {
        int r = q + 1 + (at(q + 1) == '+' || at(q + 1) == '-');
        if (is_digit(at(r)))
            q = digits_after(r + 1, is_digit);
    }
    *is_float = q > p;
    return q;
}

static int parse_value(int pos, int depth, value *v);

static int parse_array(int pos, int depth, value *v)
{
    int kept = n_nodes, kept_names = n_names; /* its elements are not kept */
    value item;
    if (depth >= FW_TOML_DEPTH)
        return too_big("nests arrays and inline tables deeper than pil-fw in C reads (32)");
    if ((pos = skip_comments_and_array_ws(pos + 1)) < 0)
        return -1;
    if (at(pos) != ']')
        for (;;) {
            if ((pos = parse_value(pos, depth + 1, &item)) < 0 ||
                (pos = skip_comments_and_array_ws(pos)) < 0)
                return -1;
            if (at(pos) == ']')
                break;
            if (at(pos) != ',')
                return fail(pos, "Unclosed array");
            if ((pos = skip_comments_and_array_ws(pos + 1)) < 0)
                return -1;
            if (at(pos) == ']')
                break;
        }
    n_nodes = kept;
    n_names = kept_names;
    v->type = FW_TOML_ARRAY;
    return pos + 1;
}

static int parse_key_value_pair(int pos, int depth, value *v)
{
    if ((pos = parse_key(pos)) < 0)
        return -1;
    if (at(pos) != '=')
        return fail(pos, "Expected '=' after a key in a key/value pair");
    return parse_value(skip_ws(pos + 1), depth, v);
}

static int parse_inline_table(int pos, int depth, value *v)
{
    int flags, table;
    if (depth >= FW_TOML_DEPTH)
        return too_big("nests arrays and inline tables deeper than pil-fw in C reads (32)");
    if ((flags = f_new(LOCAL, NULL)) < 0 || (table = d_new(DETACHED, NULL, FW_TOML_TABLE, pos)) < 0)
        return -1;
    pos = skip_ws(pos + 1);
    if (at(pos) != '}')
        for (;;) {
            int mark = n_parts, n, nest, r;
            value item;
            const part *key;
            if ((pos = parse_key_value_pair(pos, depth + 1, &item)) < 0)
                return -1;
            key = parts + mark;
            n = n_parts - mark;
            if (f_is(flags, key, n, FROZEN))
                return fail(pos, "Cannot mutate immutable namespace %s", key_repr(key, n));
            if ((r = d_nest(table, key, n - 1, 0, &nest)) != 0)
                return r < 0 ? -1 : fail(pos, "Cannot overwrite a value");
            if (d_child(nest, &key[n - 1]) >= 0)
                return fail(pos, "Duplicate inline table key %s",
                            str_repr(names + key[n - 1].name, key[n - 1].len));
            if (d_put(&item, nest, &key[n - 1]) < 0)
                return -1;
            pos = skip_ws(pos);
            if (at(pos) == '}') {
                n_parts = mark;
                break;
            }
            if (at(pos) != ',')
                return fail(pos, "Unclosed inline table");
            if ((item.type == FW_TOML_TABLE || item.type == FW_TOML_ARRAY) &&
                f_set(flags, key, n, FROZEN, 1) < 0)
                return -1;
            n_parts = mark;
            pos = skip_ws(pos + 1);
        }
    n_flagged = flags; /* its flags are its own */
    v->type = FW_TOML_TABLE;
    v->node = table;
    return pos + 1;
}

static int parse_value(int pos, int depth, value *v)
{
    int c = at(pos), end, type;
    v->node = -1;
    v->at = pos;
    v->type = FW_TOML_STRING;
    if (c == '"')
        return starts(pos, "\"\"\"") ? parse_multiline_str(pos, 0) : parse_basic_str(pos + 1, 0, 0);
    if (c == '\'')
        return starts(pos, "'''") ? parse_multiline_str(pos, 1) : parse_literal_str(pos);
    v->type = FW_TOML_BOOLEAN;
    if (c == 't' && starts(pos, "true"))
        return pos + 4;
    if (c == 'f' && starts(pos, "false"))
        return pos + 5;
    if (c == '[')
        return parse_array(pos, depth, v);
    if (c == '{')
        return parse_inline_table(pos, depth, v);
    if ((end = match_datetime(pos, &type)) >= 0) {
        if (!valid_date(pos))
            return fail(pos, "Invalid date or datetime");
        v->type = type;
        return end;
    }
    v->type = FW_TOML_TIME;
    if ((end = match_time(pos)) >= 0)
        return end;
    if ((end = match_number(pos, &type)) >= 0) {
        v->type = type ? FW_TOML_FLOAT : FW_TOML_INTEGER;
        return end;
    }
    v->type = FW_TOML_FLOAT;
    if (starts(pos, "inf") || starts(pos, "nan"))
        return pos + 3;
    if (starts(pos, "-inf") || starts(pos, "+inf") || starts(pos, "-nan") || starts(pos, "+nan"))
        return pos + 4;
    return fail(pos, "Invalid value");
}

/* ---- statements ------------------------------------------------------------------------------ */

/* the key just parsed (parts[mark...]) becomes the header */
static void set_header(int mark)
{
    int n = n_parts - mark;
    memmove(parts, parts + mark, (size_t)n * sizeof *parts);
    n_parts = n_header = n;
}

static int create_dict_rule(int pos)
{
    int mark = n_parts, n, r, table;
    const part *key;
    if ((pos = parse_key(skip_ws(pos + 1))) < 0)
        return -1;
    key = parts + mark;
    n = n_parts - mark;
    if (f_is(FW_TOML_ROOT, key, n, EXPLICIT) || f_is(FW_TOML_ROOT, key, n, FROZEN))
        return fail(pos, "Cannot declare %s twice", key_repr(key, n));
    if (f_set(FW_TOML_ROOT, key, n, EXPLICIT, 0) < 0 ||
        (r = d_nest(FW_TOML_ROOT, key, n, 1, &table)) < 0)
        return -1;
    if (r)
        return fail(pos, "Cannot overwrite a value");
    if (at(pos) != ']')
        return fail(pos, "Expected ']' at the end of a table declaration");
    set_header(mark);
    return pos + 1;
}

static int create_list_rule(int pos)
{
    int mark = n_parts, n, r, table, array;
    const part *key;
    if ((pos = parse_key(skip_ws(pos + 2))) < 0)
        return -1;
    key = parts + mark;
    n = n_parts - mark;
    if (f_is(FW_TOML_ROOT, key, n, FROZEN))
        return fail(pos, "Cannot mutate immutable namespace %s", key_repr(key, n));
    f_unset_all(FW_TOML_ROOT, key, n); /* the namespace is the new element's */
    if (f_set(FW_TOML_ROOT, key, n, EXPLICIT, 0) < 0)
        return -1;
    /* append_nest_to_list */
    if ((r = d_nest(FW_TOML_ROOT, key, n - 1, 1, &table)) < 0)
        return -1;
    array = r ? -1 : d_child(table, &key[n - 1]);
    if (r || (array >= 0 && nodes[array].type != FW_TOML_ARRAY))
        return fail(pos, "Cannot overwrite a value");
    if (array < 0 && (array = d_new(table, &key[n - 1], FW_TOML_ARRAY, pos)) < 0)
        return -1;
    if (d_new(array, NULL, FW_TOML_TABLE, pos) < 0)
        return -1;
    if (!starts(pos, "]]"))
        return fail(pos, "Expected ']]' at the end of an array declaration");
    set_header(mark);
    return pos + 2;
}

static int key_value_rule(int pos)
{
    int mark = n_parts, relative, n, r, table;
    const part *key;
    value v;
    /* the key from the document's root: the header's parts, then the pair's */
    if (n_parts + n_header > FW_TOML_NODES)
        return too_big(TOO_MANY);
    memcpy(parts + n_parts, parts, (size_t)n_header * sizeof *parts);
    n_parts += n_header;
    relative = n_parts;
    if ((pos = parse_key_value_pair(pos, 0, &v)) < 0)
        return -1;
    key = parts + mark;
    n = n_parts - mark;
    for (int i = 1; i < n_parts - relative; i++) {
        if (f_is(FW_TOML_ROOT, key, n_header + i, EXPLICIT))
            return fail(pos, "Cannot redefine namespace %s", key_repr(key, n_header + i));
        if (add_pending(key, n_header + i) < 0)
            return -1;
    }
    if (f_is(FW_TOML_ROOT, key, n - 1, FROZEN))
        return fail(pos, "Cannot mutate immutable namespace %s", key_repr(key, n - 1));
    if ((r = d_nest(FW_TOML_ROOT, key, n - 1, 1, &table)) < 0)
        return -1;
    if (r || d_child(table, &key[n - 1]) >= 0)
        return fail(pos, "Cannot overwrite a value");
    if ((v.type == FW_TOML_TABLE || v.type == FW_TOML_ARRAY) &&
        f_set(FW_TOML_ROOT, key, n, FROZEN, 1) < 0)
        return -1;
    if (d_put(&v, table, &key[n - 1]) < 0)
        return -1;
    n_parts = mark;
    return pos;
}

/* bytes.decode()'s check, with its reasons; the first byte of the sequence it refuses */
static int check_utf8(const unsigned char *s, int n)
{
    for (int i = 0; i < n;) {
        unsigned c = s[i], lo = 0x80, hi = 0xBF;
        int more;
        const char *why = NULL;
        if (c < 0x80) {
            i++;
            continue;
        }
        if (c >= 0xC2 && c <= 0xDF) {
            more = 1;
        } else if (c >= 0xE0 && c <= 0xEF) {
            more = 2;
            lo = c == 0xE0 ? 0xA0 : lo;
            hi = c == 0xED ? 0x9F : hi;
        } else if (c >= 0xF0 && c <= 0xF4) {
            more = 3;
            lo = c == 0xF0 ? 0x90 : lo;
            hi = c == 0xF4 ? 0x8F : hi;
        } else {
            more = 0;
            why = "invalid start byte";
        }
        for (int k = 1; !why && k <= more; k++) {
            if (i + k >= n)
                why = "unexpected end of data";
            else if (s[i + k] < (k == 1 ? lo : 0x80) || s[i + k] > (k == 1 ? hi : 0xBF))
                why = "invalid continuation byte";
        }
        if (why) {
            snprintf(error, (size_t)error_len, "not UTF-8 (%s at byte %d)", why, i);
            return status = FW_TOML_INVALID;
        }
        i += more + 1;
    }
    return 0;
}

int fw_toml_parse(char *doc, int len, char *err, int err_len)
{
    int pos = 0, w = 0;
    error = err;
    error_len = err_len;
    *err = 0;
    status = FW_TOML_OK;
    n_nodes = n_flagged = n_parts = n_header = n_pending = n_names = 0;
    src = doc;
    src_len = 0;
    if (len > FW_TOML_CAP) {
        too_big("longer than the 4096 bytes pil-fw in C reads");
        return status;
    }
    if (check_utf8((const unsigned char *)doc, len))
        return status;
    for (int r = 0; r < len; r++) /* src.replace("\r\n", "\n") */
        if (!(doc[r] == '\r' && r + 1 < len && doc[r + 1] == '\n'))
            doc[w++] = doc[r];
    src_len = w;
    for (;;) {
        int c;
        pos = skip_ws(pos);
        if ((c = at(pos)) == NONE)
            break;
        if (c == '\n') {
            pos++;
            continue;
        }
        if (is_bare(c) || c == '"' || c == '\'') {
            pos = key_value_rule(pos);
        } else if (c == '[') {
            finalize_pending();
            pos = at(pos + 1) == '[' ? create_list_rule(pos) : create_dict_rule(pos);
        } else if (c != '#') {
            fail(pos, "Invalid statement");
            pos = -1;
        }
        if (pos < 0 || (pos = skip_comment(skip_ws(pos))) < 0)
            return status;
        if (at(pos) == NONE)
            break;
        if (at(pos) != '\n') {
            fail(pos, "Expected newline or end of document after a statement");
            return status;
        }
        pos++;
    }
    return FW_TOML_OK;
}

/* ---- what the reader asks of it ------------------------------------------------------------ */

int fw_toml_get(int table, const char *name)
{
    size_t len = strlen(name);
    for (int i = 0; i < n_nodes; i++)
        if (nodes[i].parent == table && !nodes[i].element && nodes[i].len == len &&
            memcmp(names + nodes[i].name, name, len) == 0)
            return i;
    return -1;
}

int fw_toml_next(int table, int after)
{
    for (int i = after + 1; i < n_nodes; i++)
        if (nodes[i].parent == table && !nodes[i].element)
            return i;
    return -1;
}

const char *fw_toml_key(int node, int *len)
{
    *len = nodes[node].len;
    return names + nodes[node].name;
}

fw_toml_type fw_toml_type_of(int node)
{
    return (fw_toml_type)nodes[node].type;
}

/* repr() of a float: the fewest digits that give v again, in Python's layout */
static void float_repr(double v, char *out, int cap)
{
    char e[32], digits[20];
    int precision = 1, n = 0, i, exp10, point;
    text t = {out, 0, cap};
    if (isnan(v) || isinf(v) || v == 0) {
        snprintf(out, (size_t)cap, "%s", isnan(v) ? "nan" : isinf(v) ? (v > 0 ? "inf" : "-inf")
                                                  : signbit(v) ? "-0.0" : "0.0");
        return;
    }
    for (; precision < 17; precision++) {
        snprintf(e, sizeof e, "%.*e", precision - 1, v);
        if (strtod(e, NULL) == v)
            break;
    }
    snprintf(e, sizeof e, "%.*e", precision - 1, v);
    for (i = v < 0; e[i] != 'e'; i++)
        if (e[i] != '.')
            digits[n++] = e[i];
    exp10 = atoi(e + i + 1);
    while (n > 1 && digits[n - 1] == '0')
        n--;
    point = exp10 + 1; /* digits[0] * 10^exp10: the decimal point after `point` digits */
    if (v < 0)
        puts_(&t, "-");
    if (point <= -4 || point > 16) {
        char tail[16];
        put(&t, digits, 1);
        if (n > 1) {
            puts_(&t, ".");
            put(&t, digits + 1, n - 1);
        }
        snprintf(tail, sizeof tail, "e%c%02d", exp10 < 0 ? '-' : '+', abs(exp10));
        puts_(&t, tail);
    } else if (point <= 0) {
        puts_(&t, "0.");
        for (i = point; i < 0; i++)
            puts_(&t, "0");
        put(&t, digits, n);
    } else if (point >= n) {
        put(&t, digits, n);
        for (i = n; i < point; i++)
            puts_(&t, "0");
        puts_(&t, ".0");
    } else {
        put(&t, digits, point);
        puts_(&t, ".");
        put(&t, digits + point, n - point);
    }
}

/* int(text, 0) of a hexadecimal, octal or binary integer (text from pos to end), as float()
 * rounds it (to nearest, ties to even), and its decimal digits if below 2^1056 (a repr is
 * asked for below 2^1024 only: beyond, float() fails) */
static double radix_value(int pos, int end, int bits, char *repr, int repr_len)
{
    uint32_t limbs[33];
    char decimal[330];
    uint64_t m = 0, rest, half;
    int n = 0, sticky = 0, n_limbs = 0, wide = 0, k = (int)sizeof decimal - 1;
    long extra = 0;
    double d;
    for (int i = pos + 2; i < end; i++) {
        int digit = hex_value(at(i));
        uint64_t carry;
        if (digit < 0)
            continue; /* '_' */
        for (int b = bits - 1; b >= 0; b--) {
            int bit = digit >> b & 1;
            if (n == 0 && !bit)
                continue;
            if (n < 64) {
                m = m << 1 | (uint64_t)bit;
                n++;
            } else {
                extra++;
                sticky |= bit;
            }
        }
        carry = (uint64_t)digit; /* limbs = limbs * 2^bits + digit, for the digits */
        for (int j = 0; j < n_limbs && !wide; j++) {
            uint64_t x = (uint64_t)limbs[j] << bits | carry;
            limbs[j] = (uint32_t)x;
            carry = x >> 32;
        }
        if (carry && !wide && n_limbs < (int)(sizeof limbs / sizeof limbs[0]))
            limbs[n_limbs++] = (uint32_t)carry;
        else if (carry)
            wide = 1; /* beyond a double: no digits */
    }
    decimal[k] = 0;
    while (n_limbs > 0 && !wide) { /* divided by 10 until nothing is left */
        uint64_t r = 0;
        for (int j = n_limbs - 1; j >= 0; j--) {
            uint64_t x = r << 32 | limbs[j];
            limbs[j] = (uint32_t)(x / 10);
            r = x % 10;
        }
        decimal[--k] = (char)('0' + r);
        while (n_limbs > 0 && limbs[n_limbs - 1] == 0)
            n_limbs--;
    }
    snprintf(repr, (size_t)repr_len, "%s", decimal[k] ? decimal + k : "0");
    if (n > 53) {
        int shift = n - 53;
        rest = m & ((UINT64_C(1) << shift) - 1);
        half = UINT64_C(1) << (shift - 1);
        m >>= shift;
        extra += shift;
        if (rest > half || (rest == half && (sticky || (m & 1))))
            m++;
        if (m >> 53) {
            m >>= 1;
            extra++;
        }
    }
    d = (double)m;
    for (long i = 0; i < extra && !isinf(d); i++)
        d *= 2;
    return d;
}

int fw_toml_number(int node, double *value, char *repr, int repr_len)
{
    char *digits = scratch.digits;
    int pos = nodes[node].at, is_float, end = match_number(pos, &is_float), n = 0, zero = 1;
    if (nodes[node].type == FW_TOML_INTEGER && at(pos) == '0' &&
        (at(pos + 1) == 'x' || at(pos + 1) == 'o' || at(pos + 1) == 'b')) {
        int bits = at(pos + 1) == 'x' ? 4 : at(pos + 1) == 'o' ? 3 : 1;
        *value = radix_value(pos, end, bits, repr, repr_len);
        return isinf(*value) ? -1 : 0;
    }
    if (end < 0) /* inf, nan and their signs */
        end = pos + 3 + (at(pos) == '+' || at(pos) == '-');
    for (int i = pos; i < end; i++)
        if (at(i) != '_' && !(i == pos && at(i) == '+')) {
            digits[n++] = (char)at(i);
            zero &= !is_digit(at(i)) || at(i) == '0';
        }
    digits[n] = 0;
    *value = strtod(digits, NULL);
    if (nodes[node].type == FW_TOML_FLOAT) {
        float_repr(*value, repr, repr_len);
        return 0;
    }
    snprintf(repr, (size_t)repr_len, "%s", zero ? "0" : digits);
    return isinf(*value) ? -1 : 0;
}
