//! The shared-memory channel between the runner and one host process: a memfd mapped by both,
//! holding a request area, a response area and two signals (one per direction).
//!
//! A signal is a sequence number in the mapping. The sender writes its message, then increments
//! the number and, only if the other side said it is asleep, wakes it with `FUTEX_WAKE`. The
//! receiver spins on the number for a short while (the other process usually answers within
//! microseconds: one core each), then sleeps in `FUTEX_WAIT` (shared, not process-private, since
//! the two processes map the same memory). A call therefore costs two cache-line transfers when
//! both sides are awake, and two system calls when one had gone to sleep: never a socket.
//!
//! Who may touch which area is decided by the protocol: the runner writes the request area only
//! while the host waits for a request, and reads the response area only after the host signalled
//! its answer; the host the other way round. This file is the only one of `host` with `unsafe`.

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::sync::atomic::{AtomicU32, Ordering, fence};
use std::time::{Duration, Instant};

/// Bytes each direction can carry in one message (a batch of calls or its answers). The pages
/// are only allocated when touched.
pub(crate) const CAPACITY: usize = 4 << 20;

/// Header offsets, each signal on its own cache line.
const TO_HOST: usize = 0;
const TO_RUNNER: usize = 64;
/// Length of the request, of the response; the index of the call the host is executing.
const REQUEST_LEN: usize = 128;
const RESPONSE_LEN: usize = 132;
const CURRENT_CALL: usize = 136;
/// Planned steps (see `host::plan`): how many bytes of the answer the host has completed, so
/// that the steps before a crash are still read back.
const PROGRESS: usize = 140;
const HEADER: usize = 192;
const SIZE: usize = HEADER + 2 * CAPACITY;

/// Which direction a signal goes.
#[derive(Clone, Copy)]
pub(crate) enum Direction {
    ToHost,
    ToRunner,
}

impl Direction {
    fn offset(self) -> usize {
        match self {
            Direction::ToHost => TO_HOST,
            Direction::ToRunner => TO_RUNNER,
        }
    }
}

/// One mapping of the channel (each process has its own).
pub(crate) struct Region {
    base: *mut u8,
    fd: OwnedFd,
}

// SAFETY: the mapping is plain shared memory; every access to it goes through atomics or through
// the area the protocol gives this side exclusively (see the module comment).
unsafe impl Send for Region {}

impl Region {
    /// A new channel (runner side). The descriptor is close-on-exec: the host is handed it
    /// explicitly ([`Region::fd`]).
    pub(crate) fn create() -> io::Result<Region> {
        // SAFETY: the name is a NUL-terminated literal; memfd_create returns a new descriptor or -1.
        let fd = unsafe { libc::memfd_create(c"fmi-runner-host".as_ptr(), libc::MFD_CLOEXEC) };
        if fd < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: `fd` was just returned by memfd_create and is owned by nobody else.
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
        // SAFETY: a valid descriptor and a positive length.
        if unsafe { libc::ftruncate(fd.as_raw_fd(), SIZE as libc::off_t) } != 0 {
            return Err(io::Error::last_os_error());
        }
        Region::map(fd)
    }

    /// The channel whose descriptor the runner passed (host side).
    pub(crate) fn open(fd: RawFd) -> io::Result<Region> {
        // SAFETY: fstat only writes the struct it is given.
        let mut stat: libc::stat = unsafe { std::mem::zeroed() };
        if unsafe { libc::fstat(fd, &mut stat) } != 0 {
            return Err(io::Error::last_os_error());
        }
        if stat.st_size as usize != SIZE {
            return Err(io::Error::other(format!(
                "descriptor {fd} is not a runner channel ({} bytes, expected {SIZE})",
                stat.st_size
            )));
        }
        // SAFETY: the runner inherited this descriptor to the host for this purpose only; the
        // host takes it over.
        Region::map(unsafe { OwnedFd::from_raw_fd(fd) })
    }

    fn map(fd: OwnedFd) -> io::Result<Region> {
        // SAFETY: a shared read-write mapping of the whole file, at an address the kernel picks.
        let base = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                SIZE,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                fd.as_raw_fd(),
                0,
            )
        };
        if base == libc::MAP_FAILED {
            return Err(io::Error::last_os_error());
        }
        Ok(Region {
            base: base.cast(),
            fd,
        })
    }

    pub(crate) fn fd(&self) -> RawFd {
        self.fd.as_raw_fd()
    }

    fn word(&self, offset: usize) -> &AtomicU32 {
        // SAFETY: every offset used is inside the header, 4-byte aligned (the mapping is page
        // aligned), and the word is only ever accessed atomically, by both processes.
        unsafe { &*(self.base.add(offset) as *const AtomicU32) }
    }

    /// Raise a signal: what was written before is visible to the receiver when it sees the new
    /// number. Wakes the receiver if it sleeps.
    pub(crate) fn post(&self, d: Direction) {
        let seq = self.word(d.offset());
        seq.fetch_add(1, Ordering::SeqCst);
        if self.word(d.offset() + 4).load(Ordering::SeqCst) != 0 {
            // SAFETY: FUTEX_WAKE on a word of the shared mapping; no memory is written.
            unsafe {
                libc::syscall(
                    libc::SYS_futex,
                    seq.as_ptr(),
                    libc::FUTEX_WAKE,
                    i32::MAX,
                    std::ptr::null::<libc::timespec>(),
                    std::ptr::null::<u32>(),
                    0,
                )
            };
        }
    }

    /// Waits until the signal's number differs from `seen`, for at most `slice`: spins for up to
    /// `spin`, then sleeps. Returns the new number, or None when the slice ran out.
    pub(crate) fn wait(
        &self,
        d: Direction,
        seen: u32,
        spin: Duration,
        slice: Duration,
    ) -> Option<u32> {
        let seq = self.word(d.offset());
        let start = Instant::now();
        let mut k: u32 = 0;
        loop {
            let now = seq.load(Ordering::Acquire);
            if now != seen {
                return Some(now);
            }
            k = k.wrapping_add(1);
            if k.is_multiple_of(64) {
                if start.elapsed() >= spin {
                    break;
                }
                // On a busy machine the other side may be waiting for this very core.
                std::thread::yield_now();
            }
            std::hint::spin_loop();
        }
        let sleeping = self.word(d.offset() + 4);
        sleeping.fetch_add(1, Ordering::SeqCst);
        let deadline = start + spin + slice;
        let result = loop {
            let now = seq.load(Ordering::SeqCst);
            if now != seen {
                break Some(now);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break None;
            }
            let timeout = libc::timespec {
                tv_sec: left.as_secs() as libc::time_t,
                tv_nsec: left.subsec_nanos() as libc::c_long,
            };
            // SAFETY: FUTEX_WAIT on a word of the shared mapping with a relative timeout; it
            // returns at once if the word is no longer `seen`, so a post is never missed (the
            // poster reads `sleeping` after its increment, SeqCst on both sides).
            unsafe {
                libc::syscall(
                    libc::SYS_futex,
                    seq.as_ptr(),
                    libc::FUTEX_WAIT,
                    seen,
                    &timeout as *const libc::timespec,
                    std::ptr::null::<u32>(),
                    0,
                )
            };
        };
        sleeping.fetch_sub(1, Ordering::SeqCst);
        fence(Ordering::Acquire);
        result
    }

    pub(crate) fn set_current_call(&self, index: u32) {
        self.word(CURRENT_CALL).store(index, Ordering::Release);
    }

    pub(crate) fn current_call(&self) -> u32 {
        self.word(CURRENT_CALL).load(Ordering::Acquire)
    }

    /// Host side, during planned steps: writes `bytes` into the answer area at `offset` (what
    /// was written before it stays), then publishes that the answer's first `offset +
    /// bytes.len()` bytes are complete. Returns false (writing nothing) when they would not fit.
    pub(crate) fn publish(&self, offset: usize, bytes: &[u8]) -> bool {
        let end = offset.saturating_add(bytes.len());
        if end > CAPACITY {
            return false;
        }
        // SAFETY: `offset..end` lies inside the answer area (checked above); the runner reads
        // the area only up to the published length, or after the post that ends the answer.
        unsafe {
            std::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                self.area(Direction::ToRunner).add(offset),
                bytes.len(),
            )
        };
        self.word(PROGRESS).store(end as u32, Ordering::Release);
        true
    }

    /// Runner side, before it sends planned steps: nothing of their answer is complete yet.
    pub(crate) fn clear_progress(&self) {
        self.word(PROGRESS).store(0, Ordering::Release);
    }

    /// Runner side, once the host is gone: the part of the answer it had completed.
    pub(crate) fn read_progress(&self, out: &mut Vec<u8>) {
        let n = (self.word(PROGRESS).load(Ordering::Acquire) as usize).min(CAPACITY);
        out.clear();
        out.reserve(n);
        // SAFETY: `out` has room for `n` <= CAPACITY bytes, which the area holds; the host
        // published them complete (Release, paired with the Acquire above) and is gone.
        unsafe {
            std::ptr::copy_nonoverlapping(self.area(Direction::ToRunner), out.as_mut_ptr(), n);
            out.set_len(n);
        }
    }

    /// The published length (the runner checks it to tell a hanging host from a working one).
    pub(crate) fn progress(&self) -> u32 {
        self.word(PROGRESS).load(Ordering::Acquire)
    }

    fn area(&self, d: Direction) -> *mut u8 {
        let offset = match d {
            Direction::ToHost => HEADER,
            Direction::ToRunner => HEADER + CAPACITY,
        };
        // SAFETY: both areas lie inside the mapping of SIZE bytes.
        unsafe { self.base.add(offset) }
    }

    /// Writes a message into the area of direction `d`. The caller is the side that owns that
    /// area now (it posts `d` right after).
    pub(crate) fn write(&self, d: Direction, bytes: &[u8]) -> io::Result<()> {
        if bytes.len() > CAPACITY {
            return Err(io::Error::other(format!(
                "a message of {} bytes does not fit the channel's {CAPACITY} bytes",
                bytes.len()
            )));
        }
        // SAFETY: the area holds CAPACITY bytes; by the protocol the other process does not
        // read it until the post that follows this write.
        unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), self.area(d), bytes.len()) };
        let len = match d {
            Direction::ToHost => REQUEST_LEN,
            Direction::ToRunner => RESPONSE_LEN,
        };
        self.word(len).store(bytes.len() as u32, Ordering::Release);
        Ok(())
    }

    /// Reads the message of direction `d` into `out` (replacing its contents). The caller has
    /// seen the post of `d`, and the writer does not touch the area until it is answered.
    pub(crate) fn read(&self, d: Direction, out: &mut Vec<u8>) {
        let len = match d {
            Direction::ToHost => REQUEST_LEN,
            Direction::ToRunner => RESPONSE_LEN,
        };
        let n = (self.word(len).load(Ordering::Acquire) as usize).min(CAPACITY);
        out.clear();
        out.reserve(n);
        // SAFETY: `out` has room for `n` <= CAPACITY bytes, which the area holds; the writer is
        // waiting for this side's answer (protocol), so the bytes do not change meanwhile.
        unsafe {
            std::ptr::copy_nonoverlapping(self.area(d), out.as_mut_ptr(), n);
            out.set_len(n);
        }
    }
}

impl Drop for Region {
    fn drop(&mut self) {
        // SAFETY: the mapping was created with SIZE bytes at `base` and is unmapped once; no
        // reference into it outlives the Region (all accessors borrow `self`).
        unsafe { libc::munmap(self.base.cast(), SIZE) };
    }
}

/// Starts `command` with the channel's descriptor `fd` kept open across `exec` (it is
/// close-on-exec in the runner, so that no other child inherits it).
pub(crate) fn spawn_with_fd(
    command: &mut std::process::Command,
    fd: RawFd,
) -> io::Result<std::process::Child> {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs between fork and exec and calls only fcntl, which is
    // async-signal-safe; it allocates nothing and takes no lock.
    unsafe {
        command.pre_exec(move || {
            if libc::fcntl(fd, libc::F_SETFD, 0) != 0 {
                return Err(io::Error::last_os_error());
            }
            Ok(())
        })
    };
    command.spawn()
}

/// A host ignores Ctrl-C: the terminal sends SIGINT to the whole process group, and it is the
/// runner's to decide (stop after the next sample, keeping what was computed); a host that died
/// of it would turn the user's interruption into a crash of the FMU.
pub(crate) fn ignore_interrupts() {
    // SAFETY: setting a signal's disposition to SIG_IGN installs no handler code and touches
    // no memory of this process.
    unsafe { libc::signal(libc::SIGINT, libc::SIG_IGN) };
}

/// The name of a fatal signal ("SIGSEGV"), or its number.
pub(crate) fn signal_name(signal: i32) -> String {
    let name = match signal {
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGILL => "SIGILL",
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGTRAP => "SIGTRAP",
        libc::SIGSYS => "SIGSYS",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGINT => "SIGINT",
        libc::SIGHUP => "SIGHUP",
        _ => return format!("signal {signal}"),
    };
    name.to_owned()
}

/// The parent process id (the host checks it to leave when the runner is gone).
pub(crate) fn parent_pid() -> u32 {
    // SAFETY: getppid cannot fail and touches no memory.
    unsafe { libc::getppid() as u32 }
}
