//! A fixed-capacity FIFO of path items between the generator and the executor.

use super::path::PathItem;

/// Capacity of the lookahead, items.
pub(crate) const LOOKAHEAD: usize = 32;

/// Ring buffer of [`PathItem`]s; no allocation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lookahead {
    items: [PathItem; LOOKAHEAD],
    head: usize,
    len: usize,
}

impl Lookahead {
    pub(crate) const fn new() -> Self {
        Self {
            items: [PathItem::End; LOOKAHEAD],
            head: 0,
            len: 0,
        }
    }

    pub(crate) fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }

    pub(crate) fn is_full(&self) -> bool {
        self.len == LOOKAHEAD
    }

    /// Appends `item`; hands it back when full.
    pub(crate) fn push(&mut self, item: PathItem) -> Result<(), PathItem> {
        if self.is_full() {
            return Err(item);
        }
        self.items[(self.head + self.len) % LOOKAHEAD] = item;
        self.len += 1;
        Ok(())
    }

    pub(crate) fn front(&self) -> Option<&PathItem> {
        (self.len > 0).then(|| &self.items[self.head])
    }

    pub(crate) fn pop(&mut self) -> Option<PathItem> {
        if self.len == 0 {
            return None;
        }
        let item = self.items[self.head];
        self.head = (self.head + 1) % LOOKAHEAD;
        self.len -= 1;
        Some(item)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_come_out_in_order_and_a_full_queue_hands_the_item_back() {
        let mut q = Lookahead::new();
        for i in 0..LOOKAHEAD as u16 {
            q.push(PathItem::SegmentEnd(i)).unwrap();
        }
        assert_eq!(q.push(PathItem::End), Err(PathItem::End));
        assert_eq!(q.pop(), Some(PathItem::SegmentEnd(0)));
        q.push(PathItem::End).unwrap();
        assert_eq!(q.front(), Some(&PathItem::SegmentEnd(1)));
        for _ in 1..LOOKAHEAD {
            q.pop();
        }
        assert_eq!(q.pop(), Some(PathItem::End));
        assert_eq!(q.pop(), None);
    }
}
