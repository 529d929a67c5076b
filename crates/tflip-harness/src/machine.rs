//! This machine, for reports: CPU model and core count.

/// The CPU ([`cpu_of`] of `/proc/cpuinfo`) and the cores this process may use, e.g. "AMD EPYC
/// (family 26, model 2; AVX-512), 2 cores".
pub fn description() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    format!("{}, {cores} cores", cpu_of(&info))
}

/// The CPU of a `/proc/cpuinfo` text (its first processor): the model name, then the family
/// and model numbers and the widest of AVX-512 (`avx512f`) and AVX2 among its flags. A
/// virtual machine's model name can be as bare as "AMD EPYC" on CPUs generations apart (this
/// project's tables came from two such, one with AVX2 only and one with AVX-512), so the name
/// alone would merge their rows as one machine (`tflip table1-merge`). "unknown CPU" without
/// a model name.
pub fn cpu_of(info: &str) -> String {
    let first = info.split("\n\n").next().unwrap_or("");
    let field = |key: &str| {
        first.lines().find_map(|l| {
            let (k, v) = l.split_once(':')?;
            (k.trim() == key).then(|| v.trim().to_string())
        })
    };
    let Some(name) = field("model name") else { return "unknown CPU".into() };
    let mut extra = Vec::new();
    if let (Some(family), Some(model)) = (field("cpu family"), field("model")) {
        extra.push(format!("family {family}, model {model}"));
    }
    if let Some(flags) = field("flags") {
        let has = |f: &str| flags.split_whitespace().any(|x| x == f);
        if has("avx512f") {
            extra.push("AVX-512".to_string());
        } else if has("avx2") {
            extra.push("AVX2".to_string());
        }
    }
    if extra.is_empty() {
        name
    } else {
        format!("{name} ({})", extra.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::cpu_of;

    fn cpuinfo(family: u32, model: u32, flags: &str) -> String {
        let one = |n: u32| {
            format!("processor\t: {n}\nvendor_id\t: AuthenticAMD\ncpu family\t: {family}\nmodel\t\t: {model}\nmodel name\t: AMD EPYC\nflags\t\t: {flags}\n")
        };
        format!("{}\n{}", one(0), one(1))
    }

    /// Two CPUs that share the bare model name "AMD EPYC" are told apart by their family,
    /// model and vector extension; a text without a model name is "unknown CPU".
    #[test]
    fn machines_sharing_a_model_name_are_told_apart() {
        let zen5 = cpu_of(&cpuinfo(26, 2, "fpu sse2 avx2 fma avx512f avx512dq avx512vl"));
        let zen3 = cpu_of(&cpuinfo(25, 1, "fpu sse2 avx2 fma vaes"));
        assert_eq!(zen5, "AMD EPYC (family 26, model 2; AVX-512)");
        assert_eq!(zen3, "AMD EPYC (family 25, model 1; AVX2)");
        assert_eq!(cpu_of("processor\t: 0\nmodel name\t: Some CPU\n"), "Some CPU");
        assert_eq!(cpu_of("processor\t: 0\nflags\t: fpu\n"), "unknown CPU");
        assert_eq!(cpu_of(""), "unknown CPU");
    }
}
