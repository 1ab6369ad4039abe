/* TOML as Python's tomllib reads it, for pil-fw's --airframe file (fw_app.c): tomllib's parser
 * (Lib/tomllib/_parser.py and _re.py, Python 3.11) ported function for function, so that the C
 * takes the documents tomllib takes and refuses the others with tomllib's words at tomllib's line
 * and column. The whole document is checked (every table, every value); what is kept is its keys,
 * tables and arrays of tables (tomllib's dict), the type of each value and where a value's text
 * starts, from which a number is read when asked for.
 *
 * Statically allocated, one document at a time. Beyond what it keeps it refuses, saying so
 * (FW_TOML_TOO_BIG): a document of more than FW_TOML_CAP bytes, more than FW_TOML_NODES keys,
 * tables and flags, arrays or inline tables nested more than FW_TOML_DEPTH deep (tomllib: about
 * 300 before Python's recursion limit). */
#ifndef FW_TOML_H
#define FW_TOML_H

#define FW_TOML_CAP 4096
#define FW_TOML_NODES 1024
#define FW_TOML_DEPTH 32
#define FW_TOML_ROOT (-1) /* the document's own table */

/* A value's type, as tomllib gives it: a table is a header's, an inline one or one a dotted key
 * made; an array a literal one or an array of tables ([[name]]). */
typedef enum {
    FW_TOML_TABLE,
    FW_TOML_ARRAY,
    FW_TOML_STRING,
    FW_TOML_INTEGER,
    FW_TOML_FLOAT,
    FW_TOML_BOOLEAN,
    FW_TOML_DATETIME,
    FW_TOML_DATE,
    FW_TOML_TIME
} fw_toml_type;

enum { FW_TOML_OK = 0, FW_TOML_INVALID = 1, FW_TOML_TOO_BIG = 2 };

/* Reads text[0, len) (CRLF made LF in place, as tomllib does first). FW_TOML_OK; FW_TOML_INVALID
 * with tomllib's words in err ("Cannot overwrite a value (at line 3, column 9)"), or for bytes
 * that are not UTF-8 mavhil.airframes' ("not UTF-8 (invalid start byte at byte 19)"); or
 * FW_TOML_TOO_BIG with the limit passed. */
int fw_toml_parse(char *text, int len, char *err, int err_len);

/* The value of key name in table (FW_TOML_ROOT or a table's node), -1 if it has none. */
int fw_toml_get(int table, const char *name);
/* The key of table after the key node `after` in the document's order (-1: its first), -1 past
 * the last. */
int fw_toml_next(int table, int after);
/* A key's name (UTF-8, not NUL-terminated) and its length. */
const char *fw_toml_key(int node, int *len);
fw_toml_type fw_toml_type_of(int node);
/* An FW_TOML_INTEGER's or FW_TOML_FLOAT's value as Python's float() of it, and Python's repr()
 * of the value read (an integer's digits, a float's shortest repr) in repr; 0, or -1 for an
 * integer beyond a double (Python's OverflowError). */
int fw_toml_number(int node, double *value, char *repr, int repr_len);

#endif
