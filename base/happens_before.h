// Happens-before edges for ThreadSanitizer across hand-offs made inside oneTBB.
//
// Debian's libtbb is not built with -fsanitize=thread, so TSan does not see the synchronisation
// of TBB's scheduler: a task spawned by one thread and run (stolen) by another looks to it like
// two unsynchronised threads, and every access that crosses is reported as a race. These calls
// tell TSan about each hand-off we rely on, so that what remains reported is a real race in our
// code (for example two row blocks of a parallel_for writing the same bytes). Outside a TSan
// build they compile to nothing.
//
// Use one sync object per direction: `release` on the sending side before the hand-off and
// `acquire` on the receiving side. A sync object released by several senders (the blocks of a
// parallel_for before their join) accumulates all of them, so the receiver sees every sender.
// Never let senders acquire the object they release into: that would order them among themselves
// and hide races between them.
#pragma once

#if defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define MF_UNDER_TSAN 1
#endif
#endif
#if !defined(MF_UNDER_TSAN) && defined(__SANITIZE_THREAD__)
#define MF_UNDER_TSAN 1
#endif

#ifdef MF_UNDER_TSAN
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
#endif

namespace mf {

// Everything this thread did so far happens before whatever follows a later acquire(sync).
inline void tsan_release([[maybe_unused]] const void* sync) {
#ifdef MF_UNDER_TSAN
  __tsan_release(const_cast<void*>(sync));
#endif
}

// What every thread did before its release(sync) happens before what this thread does next.
inline void tsan_acquire([[maybe_unused]] const void* sync) {
#ifdef MF_UNDER_TSAN
  __tsan_acquire(const_cast<void*>(sync));
#endif
}

}  // namespace mf
