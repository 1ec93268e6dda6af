#include "c_locale.h"

void sv_c_locale_enter(sv_c_locale *l)
{
    l->c = newlocale(LC_ALL_MASK, "C", (locale_t)0);
    l->prev = l->c ? uselocale(l->c) : (locale_t)0;
}

void sv_c_locale_leave(sv_c_locale *l)
{
    if (!l->c) return;
    uselocale(l->prev);
    freelocale(l->c);
    l->c = l->prev = (locale_t)0;
}
