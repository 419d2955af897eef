//! Buffers whose memory is resident from the start.
//!
//! A fresh large allocation is only address space: the kernel maps each 4 KiB page at its
//! first write, a page fault of a microsecond or more. A ring that the 2 kHz loop fills row by
//! row would take those faults on the per-tick path, one every tick or two, until it has gone
//! round once (the flight recorder's 2 s, each session chunk's first use). These helpers write
//! every element when the buffer is made, at start-up.
//!
//! The fill must not be zero: a zeroed allocation may be requested from the allocator as
//! "zeroed" (`calloc`, fresh pages mapped lazily), which maps nothing.

/// A vector of `len` copies of `fill` (non-zero: see the [module docs](self)), every page
/// written.
pub fn filled<T: Clone>(len: usize, fill: T) -> Vec<T> {
    let mut v = Vec::with_capacity(len);
    v.resize(len, fill);
    v
}

/// An empty vector with room for `capacity` elements, every page of that room written once
/// (with `fill`, then cleared): pushing up to `capacity` faults no page.
pub fn reserved<T: Clone>(capacity: usize, fill: T) -> Vec<T> {
    let mut v = filled(capacity, fill);
    v.clear();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filled_and_reserved_have_the_asked_length_and_room() {
        let v = filled(10_000, f64::NAN);
        assert_eq!(v.len(), 10_000);
        assert!(v.iter().all(|x| x.is_nan()));
        let r: Vec<u64> = reserved(10_000, u64::MAX);
        assert!(r.is_empty());
        assert!(r.capacity() >= 10_000);
    }
}
