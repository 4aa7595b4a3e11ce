use core::fmt;

/// At most `N` items kept in order in a fixed array: the entries of a report, the
/// samples of a batch. Only the first `len` items are live; the rest hold the filler
/// given to [`BoundedList::new`] and are never seen through the API.
///
/// Written here rather than taken from `heapless::Vec` because the packets that carry
/// these lists are `Copy` (the firmware hands them around by value) and
/// `heapless::Vec` is not.
#[derive(Clone, Copy)]
pub struct BoundedList<T, const N: usize> {
    len: u8,
    items: [T; N],
}

impl<T: Copy, const N: usize> BoundedList<T, N> {
    /// `len` is a `u8`: wire counts are one byte.
    const CAPACITY_FITS_U8: () = assert!(N <= u8::MAX as usize);

    /// An empty list; `filler` only occupies the unused slots.
    #[must_use]
    pub const fn new(filler: T) -> Self {
        let () = Self::CAPACITY_FITS_U8;
        BoundedList { len: 0, items: [filler; N] }
    }

    /// Appends an item; gives it back when the list is full.
    pub fn push(&mut self, item: T) -> Result<(), T> {
        if self.is_full() {
            return Err(item);
        }
        self.items[self.len as usize] = item;
        self.len += 1;
        Ok(())
    }

    /// Appends an item, first dropping the oldest one when the list is full (a window
    /// over the newest `N`). True when an item was dropped.
    pub fn push_dropping_oldest(&mut self, item: T) -> bool {
        let full = self.is_full();
        if full {
            self.items.copy_within(1.., 0);
            self.len -= 1;
        }
        self.items[self.len as usize] = item;
        self.len += 1;
        full
    }

    /// Removes every item.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// The items, in the order pushed.
    #[must_use]
    pub fn as_slice(&self) -> &[T] {
        &self.items[..self.len as usize]
    }

    /// Number of items.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True when the list holds no item.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// True when the list holds `N` items.
    #[must_use]
    pub fn is_full(&self) -> bool {
        self.len as usize >= N
    }
}

/// Equal when the live items are; the filler slots do not count.
impl<T: Copy + PartialEq, const N: usize> PartialEq for BoundedList<T, N> {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl<T: Copy + Eq, const N: usize> Eq for BoundedList<T, N> {}

/// Shows the live items only.
impl<T: Copy + fmt::Debug, const N: usize> fmt::Debug for BoundedList<T, N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

#[cfg(feature = "defmt")]
impl<T: Copy + defmt::Format, const N: usize> defmt::Format for BoundedList<T, N> {
    fn format(&self, f: defmt::Formatter<'_>) {
        defmt::write!(f, "{}", self.as_slice());
    }
}

#[cfg(test)]
mod tests {
    use super::BoundedList;

    #[test]
    fn push_stops_at_capacity_and_gives_the_item_back() {
        let mut list = BoundedList::<u16, 2>::new(0);
        assert!(list.is_empty());
        assert_eq!(list.push(7), Ok(()));
        assert_eq!(list.push(9), Ok(()));
        assert!(list.is_full());
        assert_eq!(list.push(11), Err(11));
        assert_eq!(list.as_slice(), &[7, 9]);
        assert_eq!(list.len(), 2);
    }

    #[test]
    fn push_dropping_oldest_keeps_the_newest() {
        let mut list = BoundedList::<u16, 3>::new(0);
        assert!(!list.push_dropping_oldest(1));
        assert!(!list.push_dropping_oldest(2));
        assert!(!list.push_dropping_oldest(3));
        assert!(list.push_dropping_oldest(4));
        assert_eq!(list.as_slice(), &[2, 3, 4]);
        list.clear();
        assert!(list.is_empty());
    }

    #[test]
    fn filler_does_not_affect_equality() {
        let mut a = BoundedList::<u16, 3>::new(0);
        let mut b = BoundedList::<u16, 3>::new(5);
        assert_eq!(a, b);
        a.push(1).unwrap();
        b.push(1).unwrap();
        assert_eq!(a, b);
        b.push(2).unwrap();
        assert_ne!(a, b);
    }
}
