//! `--shard I/N`: run every N-th item starting at the I-th (1-based), so a job array (Slurm,
//! GNU parallel) can spread a table's rows or a sweep's configurations over N machines; the
//! shards' JSON outputs are merged afterwards (`tflip table1-merge`, `tflip sweep-merge`).
use std::str::FromStr;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 1-based.
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Whether item `k` (0-based, in the full list's order) belongs to this shard.
    pub fn keeps(&self, k: usize) -> bool {
        k % self.count == self.index - 1
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let err = || format!("--shard expects I/N with 1 ≤ I ≤ N (e.g. 2/4), got '{s}'");
        let (i, n) = s.split_once('/').ok_or_else(err)?;
        let (index, count): (usize, usize) = (i.trim().parse().map_err(|_| err())?, n.trim().parse().map_err(|_| err())?);
        if count == 0 || index == 0 || index > count {
            return Err(err());
        }
        Ok(Shard { index, count })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn shards_partition_the_items() {
        for n in 1..6 {
            let mut seen = vec![0; 23];
            for i in 1..=n {
                let s: Shard = format!("{i}/{n}").parse().unwrap();
                (0..23).filter(|&k| s.keeps(k)).for_each(|k| seen[k] += 1);
            }
            assert!(seen.iter().all(|&c| c == 1), "{n}: {seen:?}");
        }
        // Shard I of N takes items I−1, I−1+N, … (rows I, I+N, … as `--shard` documents).
        let s: Shard = "2/4".parse().unwrap();
        assert_eq!((0..12).filter(|&k| s.keeps(k)).collect::<Vec<_>>(), [1, 5, 9]);
        for bad in ["0/3", "4/3", "1/0", "2", "a/b", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
