/*
 * Test-only stand-in for bcryptprimitives.dll, which Wine 8 lacks.
 *
 * Rust's standard library (1.78 and later) imports ProcessPrng from bcryptprimitives.dll,
 * which every Windows 10 and 11 has. Wine 8.0 does not ship that DLL, so no Rust .exe or
 * .dll loads under it. tests/platforms/wine-run builds this file with mingw into a
 * directory on WINEPATH. It is never put into an FMU: the shipped DLLs keep importing the
 * real one from the system.
 *
 * ProcessPrng fills the buffer from the system RNG and always returns TRUE; here it is
 * RtlGenRandom (advapi32's SystemFunction036), which Wine implements.
 */
#include <windows.h>
#include <ntsecapi.h>

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length)
{
    /* RtlGenRandom takes a ULONG length: feed it in chunks. */
    while (length > 0) {
        ULONG chunk = length > 0x40000000 ? 0x40000000 : (ULONG)length;
        if (!RtlGenRandom(data, chunk)) {
            return FALSE;
        }
        data += chunk;
        length -= chunk;
    }
    return TRUE;
}
