/* Mesh text is read and written in the C locale whatever the host program set: linked
 * into an application with a comma-decimal locale (setlocale(LC_ALL, "") in Germany),
 * strtod would stop at the point of "0.5" and printf would write "0,5". The switch is
 * per thread (POSIX uselocale), so other threads of the host keep their locale. */
#ifndef SIRVDB_C_LOCALE_H
#define SIRVDB_C_LOCALE_H

#include <locale.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct sv_c_locale {
    locale_t c, prev; /* (locale_t)0 when the switch could not be made */
} sv_c_locale;

/* Makes this thread's locale the C locale until sv_c_locale_leave(l). Never fails: without
 * memory for the locale object the thread keeps its own (and a comma locale misreads). */
void sv_c_locale_enter(sv_c_locale *l);

/* Gives this thread back the locale it had at sv_c_locale_enter(l). */
void sv_c_locale_leave(sv_c_locale *l);

#ifdef __cplusplus
}
#endif
#endif
