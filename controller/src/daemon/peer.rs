//! Who is at the other end of a Unix socket, as the kernel says (not as the peer says): its
//! process id, user, primary group and supplementary groups at the time it connected.

use std::os::fd::AsRawFd;
use std::os::unix::net::UnixStream;

/// Supplementary groups read per peer; a peer in more groups is judged on the first ones only
/// (Linux allows 65536, real operators have a handful).
pub const MAX_PEER_GROUPS: usize = 64;

/// `SO_PEERGROUPS` (Linux 4.13+): the asm-generic value, which x86-64, AArch64, Arm and RISC-V
/// use (the `libc` crate does not export it for glibc targets).
const SO_PEERGROUPS: libc::c_int = 59;

/// The credentials of a connected peer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeerCredentials {
    /// The peer's process id when it connected.
    pub pid: i32,
    /// Its effective user id.
    pub uid: u32,
    /// Its effective primary group id.
    pub gid: u32,
    groups: [u32; MAX_PEER_GROUPS],
    group_count: usize,
}

impl PeerCredentials {
    /// Credentials with the given supplementary groups (for tests and for peers read here).
    pub fn new(pid: i32, uid: u32, gid: u32, groups: &[u32]) -> Self {
        let mut all = [0; MAX_PEER_GROUPS];
        let n = groups.len().min(MAX_PEER_GROUPS);
        all[..n].copy_from_slice(&groups[..n]);
        Self {
            pid,
            uid,
            gid,
            groups: all,
            group_count: n,
        }
    }

    /// Reads the credentials of `stream`'s peer from the kernel. Supplementary groups come from
    /// `SO_PEERGROUPS`; on a kernel without it the peer is judged on its primary group alone.
    pub fn of(stream: &UnixStream) -> std::io::Result<Self> {
        let fd = stream.as_raw_fd();
        let mut cred = libc::ucred {
            pid: 0,
            uid: 0,
            gid: 0,
        };
        let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
        // SAFETY: `cred` and `len` are valid for writes of the sizes given; `fd` is an open socket.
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
            return Err(std::io::Error::last_os_error());
        }
        let mut groups = [0u32; MAX_PEER_GROUPS];
        let mut len = std::mem::size_of_val(&groups) as libc::socklen_t;
        // SAFETY: as above; the kernel writes at most `len` bytes of gid_t (u32) values.
        let rc = unsafe {
            libc::getsockopt(
                fd,
                libc::SOL_SOCKET,
                SO_PEERGROUPS,
                groups.as_mut_ptr().cast(),
                &mut len,
            )
        };
        let group_count = if rc == 0 {
            len as usize / std::mem::size_of::<u32>()
        } else {
            // ERANGE (in more than MAX_PEER_GROUPS groups) or ENOPROTOOPT (an old kernel): the
            // peer is judged on its primary group alone, which can refuse more, never admit more.
            0
        };
        Ok(Self {
            pid: cred.pid,
            uid: cred.uid,
            gid: cred.gid,
            groups,
            group_count: group_count.min(MAX_PEER_GROUPS),
        })
    }

    /// Whether the peer is in group `gid`, as its primary or a supplementary group.
    pub fn in_group(&self, gid: u32) -> bool {
        self.gid == gid || self.groups[..self.group_count].contains(&gid)
    }
}

/// The group id of the group named `name` on this host, `None` if there is none.
pub fn group_id(name: &str) -> std::io::Result<Option<u32>> {
    let c_name = std::ffi::CString::new(name)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidInput, "NUL in group name"))?;
    let mut group: libc::group = unsafe { std::mem::zeroed() };
    let mut buffer = vec![0 as libc::c_char; 16 * 1024];
    let mut result: *mut libc::group = std::ptr::null_mut();
    // SAFETY: every pointer is valid for the sizes given; `result` is set to `&group` or null.
    let rc = unsafe {
        libc::getgrnam_r(
            c_name.as_ptr(),
            &mut group,
            buffer.as_mut_ptr(),
            buffer.len(),
            &mut result,
        )
    };
    if rc != 0 {
        return Err(std::io::Error::from_raw_os_error(rc));
    }
    Ok((!result.is_null()).then_some(group.gr_gid))
}

/// The effective user id of this process.
pub fn own_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kernel_names_the_peer_of_a_socket_pair() {
        let (a, _b) = UnixStream::pair().unwrap();
        let peer = PeerCredentials::of(&a).unwrap();
        assert_eq!(peer.pid, std::process::id() as i32);
        assert_eq!(peer.uid, own_uid());
        // SAFETY: getegid has no preconditions.
        assert!(peer.in_group(unsafe { libc::getegid() }));
    }

    #[test]
    fn groups_are_looked_up_by_name() {
        assert_eq!(group_id("root").unwrap(), Some(0));
        assert_eq!(group_id("no-such-group-here").unwrap(), None);
    }
}
