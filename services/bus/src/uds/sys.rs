//! The few socket calls that std does not offer: a gathered non-blocking send without
//! SIGPIPE, the bytes still queued on a socket, its send buffer, and poll.

use std::io;
use std::os::fd::RawFd;
use std::time::Duration;

/// Sends the bytes of `parts` after the first `skip`, without blocking and without SIGPIPE
/// (a gone peer is `EPIPE`); returns how many were taken.
pub(crate) fn send_from(fd: RawFd, parts: [&[u8]; 2], skip: usize) -> io::Result<usize> {
    let mut iov = [libc::iovec {
        iov_base: std::ptr::null_mut(),
        iov_len: 0,
    }; 2];
    let (mut count, mut skip) = (0, skip);
    for part in parts {
        if skip >= part.len() {
            skip -= part.len();
            continue;
        }
        let rest = &part[skip..];
        skip = 0;
        iov[count] = libc::iovec {
            iov_base: rest.as_ptr() as *mut libc::c_void,
            iov_len: rest.len(),
        };
        count += 1;
    }
    if count == 0 {
        return Ok(0);
    }
    // SAFETY: a zeroed msghdr is valid (no name, no control data).
    let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
    msg.msg_iov = iov.as_mut_ptr();
    msg.msg_iovlen = count as _;
    // SAFETY: the iovecs point into slices that live for the call; sendmsg only reads them.
    let sent = unsafe { libc::sendmsg(fd, &msg, libc::MSG_NOSIGNAL | libc::MSG_DONTWAIT) };
    if sent < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(sent as usize)
}

/// Bytes written to a Unix stream socket that its peer has not read yet (as the kernel
/// accounts them against the send buffer).
#[cfg(feature = "copy-transport")]
pub(crate) fn queued_bytes(fd: RawFd) -> io::Result<usize> {
    let mut queued: libc::c_int = 0;
    // SAFETY: TIOCOUTQ (SIOCOUTQ) writes one int.
    let rc = unsafe { libc::ioctl(fd, libc::TIOCOUTQ, &mut queued) };
    if rc < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(queued.max(0) as usize)
}

/// Asks for a send buffer of `bytes` (the kernel caps it at `net.core.wmem_max` and doubles
/// it for its bookkeeping); returns the size granted.
#[cfg(feature = "copy-transport")]
pub(crate) fn set_send_buffer(fd: RawFd, bytes: usize) -> io::Result<usize> {
    let want = bytes.min(i32::MAX as usize) as libc::c_int;
    let size = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: SO_SNDBUF takes one int.
    let rc = unsafe {
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            &want as *const libc::c_int as *const libc::c_void,
            size,
        )
    };
    if rc < 0 {
        return Err(io::Error::last_os_error());
    }
    let (mut got, mut len): (libc::c_int, libc::socklen_t) = (0, size);
    // SAFETY: SO_SNDBUF reads back one int.
    let rc = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            &mut got as *mut libc::c_int as *mut libc::c_void,
            &mut len,
        )
    };
    if rc < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(got.max(0) as usize)
}

/// `ppoll` on `fds` for at most `timeout` (None: no limit); returns how many have events.
/// A signal ends it with `ErrorKind::Interrupted`.
pub(crate) fn poll(fds: &mut [libc::pollfd], timeout: Option<Duration>) -> io::Result<usize> {
    let ts = timeout.map(|t| libc::timespec {
        tv_sec: t.as_secs().min(i32::MAX as u64) as libc::time_t,
        tv_nsec: t.subsec_nanos() as libc::c_long,
    });
    let ts_ptr = ts
        .as_ref()
        .map_or(std::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: fds is a valid array of its length; the timespec lives for the call; a null
    // signal mask keeps the thread's own.
    let rc = unsafe {
        libc::ppoll(
            fds.as_mut_ptr(),
            fds.len() as libc::nfds_t,
            ts_ptr,
            std::ptr::null(),
        )
    };
    if rc < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(rc as usize)
}

/// Waits until `fd` can take more bytes or `timeout` passes; returns whether it can.
pub(crate) fn wait_writable(fd: RawFd, timeout: Duration) -> io::Result<bool> {
    let mut fds = [libc::pollfd {
        fd,
        events: libc::POLLOUT,
        revents: 0,
    }];
    loop {
        match poll(&mut fds, Some(timeout)) {
            Ok(n) => return Ok(n > 0),
            // A signal (SIGINT/SIGTERM): finish the frame anyway, the waiter reports the stop.
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        }
    }
}

/// The user id of the process at the other end of a connected Unix socket (SO_PEERCRED).
#[cfg(feature = "copy-transport")]
pub(crate) fn peer_uid(fd: RawFd) -> io::Result<u32> {
    // SAFETY: a zeroed ucred is valid; getsockopt writes at most `len` bytes into it.
    let mut cred: libc::ucred = unsafe { std::mem::zeroed() };
    let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
    // SAFETY: `cred` and `len` outlive the call and `len` is the size of `cred`.
    let rc = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_PEERCRED,
            (&mut cred as *mut libc::ucred).cast(),
            &mut len,
        )
    };
    if rc != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(cred.uid)
}

#[cfg(feature = "copy-transport")]
pub(crate) use crate::private_dir::own_uid;

#[cfg(all(test, feature = "copy-transport"))]
mod tests {
    use super::*;
    use std::os::fd::AsRawFd;
    use std::os::unix::net::{UnixListener, UnixStream};

    /// Run as another user by the test below: connects to the socket it is given.
    #[test]
    fn connect_as_told() {
        if let Some(path) = std::env::var_os("AEOS_TEST_CONNECT_TO") {
            let _stream = UnixStream::connect(path).expect("connect");
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
    }

    #[test]
    fn the_peer_of_a_socket_is_named_by_its_user() {
        let (a, _b) = UnixStream::pair().unwrap();
        assert_eq!(peer_uid(a.as_raw_fd()).unwrap(), own_uid());
        if own_uid() != 0 {
            return; // only root may start a process as another user
        }
        use std::os::unix::fs::PermissionsExt;
        use std::os::unix::process::CommandExt;
        let dir = tempfile::tempdir().unwrap();
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o777)).unwrap();
        let path = dir.path().join("s.sock");
        let listener = UnixListener::bind(&path).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o777)).unwrap();
        let nobody = 65534;
        let mut child = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "uds::sys::tests::connect_as_told",
                "--test-threads",
                "1",
            ])
            .env("AEOS_TEST_CONNECT_TO", &path)
            .uid(nobody)
            .gid(nobody)
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let (stream, _) = listener.accept().unwrap();
        assert_eq!(peer_uid(stream.as_raw_fd()).unwrap(), nobody);
        assert!(child.wait().unwrap().success());
    }
}
