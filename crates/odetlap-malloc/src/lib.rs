//! glibc's allocator tuned for the `odetlap` tool: the tool's one foreign call, in a
//! crate of its own so that every other crate of the project forbids unsafe code. The
//! library never calls it (an application chooses its allocator's settings).

/// Tells glibc's allocator to keep freed blocks of up to 32 MiB for reuse instead of
/// handing them back to the kernel at once: the searches free and allocate grid-sized
/// buffers thousands of times, and fresh pages from the kernel (faulted and zeroed) made a
/// fifth of the compression time (`N44W072.hgt` within 20 m, 2 threads: 5.2 s to 4.3 s,
/// peak memory 78 to 75 MB). One arena for all threads, so that what one thread frees
/// another reuses (with an arena each, a 1024x1024 grid under `--bytes 100000` peaked at
/// 161 MiB instead of 139, for the same time). Other platforms' allocators are left as
/// they are. Call it first in `main`, before any other thread starts.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use std::ffi::c_int;
        extern "C" {
            fn mallopt(param: c_int, value: c_int) -> c_int;
        }
        const M_TRIM_THRESHOLD: c_int = -1;
        const M_MMAP_THRESHOLD: c_int = -3;
        const M_ARENA_MAX: c_int = -8;
        // SAFETY: mallopt sets three of glibc's allocator parameters under the main
        // arena's lock and takes no pointer; a refused value leaves the default. glibc
        // means it for a program's start (its manual: "MT-Unsafe init"), and the one
        // caller, the tool's `main`, calls it before any other thread exists.
        unsafe {
            mallopt(M_MMAP_THRESHOLD, 32 << 20);
            mallopt(M_TRIM_THRESHOLD, 1 << 30);
            mallopt(M_ARENA_MAX, 1);
        }
    }
}
