//! The real-time loop's hygiene on Linux (`spg drive --realtime`): before the robot's loop
//! starts on the calling thread, lock the process's memory, pre-fault the thread's stack, pin the
//! thread to a core and put it on `SCHED_FIFO`. What the system refuses is reported, never
//! silent, and never fatal: each step says what it did or why it could not ([`Step`]).
//!
//! Memory is locked (`mlockall(MCL_CURRENT | MCL_FUTURE)`) only where that cannot make a later
//! allocation fail: for a process with `CAP_IPC_LOCK` (which the limit does not bind; root in a
//! container may lack it), or under an unlimited `RLIMIT_MEMLOCK`. Under a finite limit every
//! later allocation past it would fail, so the lock is refused with the limit named
//! ([`memory_lock_allowed`]).

//!
//! And the clock a loop's cost is measured with on a shared machine, [`thread_cpu_seconds`].

// The system calls are libc's (`mlockall`, `sched_setaffinity`, `pthread_setschedparam`, `clock_gettime`): the
// one module of the program with `unsafe` blocks, each a single call with its safety stated.
#![allow(unsafe_code)]

/// One step of the preparation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Step {
    /// Done, and what was done.
    Done(String),
    /// Refused by the system, and why; the loop runs without it.
    Refused(String),
}

/// What the preparation of the loop's thread did, step by step.
pub fn prepare_current_thread(cpu: Option<usize>) -> Vec<Step> {
    let mut steps = vec![lock_memory(), prefault_stack()];
    if let Some(cpu) = cpu {
        steps.push(pin_current_thread(cpu));
    }
    steps.push(fifo_current_thread());
    steps.push(kernel());
    steps
}

/// Bytes of stack touched before the loop, so that its first cycles take no page faults there.
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

/// Whether locking all present and future memory is safe for a process that holds
/// `CAP_IPC_LOCK` or not, under the memory-lock limit `limit` (bytes, `None` for unlimited):
/// `Err` says why not.
pub fn memory_lock_allowed(ipc_lock: bool, limit: Option<u64>) -> Result<(), String> {
    match (ipc_lock, limit) {
        (true, _) | (_, None) => Ok(()),
        (false, Some(bytes)) => Err(format!(
            "RLIMIT_MEMLOCK is {bytes} bytes: locking every future allocation would make those past \
             it fail (raise it, e.g. `ulimit -l unlimited`, or give the program CAP_IPC_LOCK)"
        )),
    }
}

fn errno_text() -> String {
    std::io::Error::last_os_error().to_string()
}

#[cfg(target_os = "linux")]
fn lock_memory() -> Step {
    // SAFETY: getrlimit writes into the struct it is given.
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    let limit = if unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) } == 0 {
        (limit.rlim_cur != libc::RLIM_INFINITY).then_some(limit.rlim_cur)
    } else {
        Some(0)
    };
    if let Err(why) = memory_lock_allowed(has_ipc_lock(), limit) {
        return Step::Refused(format!("memory not locked: {why}"));
    }
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        Step::Done("memory locked (mlockall, present and future pages)".into())
    } else {
        Step::Refused(format!("memory not locked: mlockall: {}", errno_text()))
    }
}

/// `CAP_IPC_LOCK` (capability 14) in the process's effective set (`/proc/self/status`).
#[cfg(target_os = "linux")]
fn has_ipc_lock() -> bool {
    const CAP_IPC_LOCK: u32 = 14;
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|status| {
            let hex = status.lines().find_map(|l| l.strip_prefix("CapEff:"))?;
            u64::from_str_radix(hex.trim(), 16).ok()
        })
        .is_some_and(|caps| caps & (1 << CAP_IPC_LOCK) != 0)
}

#[inline(never)]
fn prefault_stack() -> Step {
    let mut block = [0u8; PREFAULT_STACK_BYTES];
    for page in block.chunks_mut(4096) {
        page[0] = 1;
    }
    std::hint::black_box(&block);
    Step::Done(format!(
        "stack pre-faulted ({} KiB)",
        PREFAULT_STACK_BYTES / 1024
    ))
}

#[cfg(target_os = "linux")]
/// Pins the calling thread to `cpu`.
pub fn pin_current_thread(cpu: usize) -> Step {
    let cpus = std::thread::available_parallelism().map_or(0, usize::from);
    if cpu >= libc::CPU_SETSIZE as usize {
        return Step::Refused(format!(
            "not pinned: CPU {cpu} is beyond the {} a CPU set holds",
            libc::CPU_SETSIZE
        ));
    }
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes within it (cpu checked
    // above); sched_setaffinity(0, …) applies to the calling thread.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Step::Done(format!("loop thread pinned to CPU {cpu}"))
    } else {
        Step::Refused(format!(
            "not pinned to CPU {cpu} ({cpus} available to this process): {}",
            errno_text()
        ))
    }
}

#[cfg(target_os = "linux")]
fn fifo_current_thread() -> Step {
    // SAFETY: sched_get_priority_max takes a policy only.
    let priority = unsafe { libc::sched_get_priority_max(libc::SCHED_FIFO) };
    if priority < 0 {
        return Step::Refused(format!("no SCHED_FIFO priority: {}", errno_text()));
    }
    // SAFETY: zeroed sched_param with its priority set; the calling thread's handle.
    let rc = unsafe {
        let mut param: libc::sched_param = std::mem::zeroed();
        param.sched_priority = priority;
        libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param)
    };
    if rc == 0 {
        Step::Done(format!("loop thread on SCHED_FIFO at priority {priority}"))
    } else {
        Step::Refused(format!(
            "loop thread not on SCHED_FIFO (priority {priority}): {}; it runs at normal priority",
            std::io::Error::from_raw_os_error(rc)
        ))
    }
}

#[cfg(target_os = "linux")]
fn kernel() -> Step {
    match std::fs::read_to_string("/sys/kernel/realtime") {
        Ok(s) if s.trim() == "1" => Step::Done("PREEMPT_RT kernel".into()),
        _ => Step::Refused(
            "the kernel is not PREEMPT_RT (/sys/kernel/realtime): the loop's deadline is not \
             guaranteed under load"
                .into(),
        ),
    }
}

/// The CPU time the calling thread has used so far (s), from the thread's own clock: what a
/// piece of work costs without the time the system gave other threads (a step's cost on a shared
/// machine, which wall time overstates whenever the thread is preempted). `None` where the
/// system has no such clock.
#[cfg(target_os = "linux")]
pub fn thread_cpu_seconds() -> Option<f64> {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    (rc == 0).then_some(t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9)
}

/// See the Linux version: no per-thread clock here.
#[cfg(not(target_os = "linux"))]
pub fn thread_cpu_seconds() -> Option<f64> {
    None
}

#[cfg(not(target_os = "linux"))]
fn lock_memory() -> Step {
    Step::Refused("memory not locked: only on Linux".into())
}

#[cfg(not(target_os = "linux"))]
/// See the Linux version.
pub fn pin_current_thread(cpu: usize) -> Step {
    Step::Refused(format!("not pinned to CPU {cpu}: only on Linux"))
}

#[cfg(not(target_os = "linux"))]
fn fifo_current_thread() -> Step {
    Step::Refused("loop thread not on SCHED_FIFO: only on Linux".into())
}

#[cfg(not(target_os = "linux"))]
fn kernel() -> Step {
    Step::Refused("not a PREEMPT_RT kernel: only on Linux".into())
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn memory_is_locked_only_where_later_allocations_cannot_fail() {
        assert_eq!(memory_lock_allowed(true, Some(8 << 20)), Ok(()));
        assert_eq!(memory_lock_allowed(false, None), Ok(()));
        let why = memory_lock_allowed(false, Some(8 << 20)).unwrap_err();
        assert!(why.contains("8388608 bytes"), "{why}");
    }

    #[test]
    fn a_thread_is_pinned_to_the_cpu_it_names_and_a_missing_cpu_is_refused() {
        std::thread::spawn(|| {
            assert_eq!(
                pin_current_thread(0),
                Step::Done("loop thread pinned to CPU 0".into())
            );
            // SAFETY: sched_getcpu has no preconditions.
            assert_eq!(unsafe { libc::sched_getcpu() }, 0);
            match pin_current_thread(100_000) {
                Step::Refused(why) => assert!(why.contains("CPU 100000"), "{why}"),
                done => panic!("{done:?}"),
            }
            match pin_current_thread(1023) {
                Step::Refused(why) => assert!(why.contains("not pinned to CPU 1023"), "{why}"),
                done => panic!("{done:?}"),
            }
        })
        .join()
        .unwrap();
    }

    #[test]
    fn sched_fifo_is_what_the_report_says() {
        std::thread::spawn(|| {
            let step = fifo_current_thread();
            // SAFETY: the calling thread's policy.
            let policy = unsafe {
                let mut policy = 0;
                let mut param: libc::sched_param = std::mem::zeroed();
                libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param);
                policy
            };
            match step {
                Step::Done(_) => assert_eq!(policy, libc::SCHED_FIFO),
                Step::Refused(why) => {
                    assert!(why.contains("SCHED_FIFO"), "{why}");
                    assert_eq!(policy, libc::SCHED_OTHER);
                }
            }
        })
        .join()
        .unwrap();
    }
}
