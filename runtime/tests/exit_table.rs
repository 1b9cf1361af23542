//! README's exit-code table is the code's: the same codes in the same order,
//! each with the name `tauguard::exit::TABLE` gives it (and messages print).

use tauguard::exit;

/// `(code, name)` of each row of README's "Exit codes" table.
fn readme_table() -> Vec<(u8, String)> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md");
    let readme = std::fs::read_to_string(path).expect("README.md");
    let section = readme
        .split("### Exit codes\n")
        .nth(1)
        .expect("README has an Exit codes section");
    let mut rows = Vec::new();
    for line in section
        .lines()
        .skip_while(|l| !l.starts_with("| code |"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
    {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let code = cells[1]
            .parse()
            .unwrap_or_else(|_| panic!("not a code: {line}"));
        let name = cells[2].trim_matches('`').to_string();
        rows.push((code, name));
    }
    rows
}

#[test]
fn the_readme_exit_code_table_is_the_codes() {
    let readme = readme_table();
    let code: Vec<(u8, String)> = exit::TABLE
        .iter()
        .map(|(c, n)| (*c, n.to_string()))
        .collect();
    assert_eq!(readme, code, "README's exit codes vs tauguard::exit::TABLE");
}

#[test]
fn the_table_decides_which_codes_a_process_of_a_run_may_give() {
    for (c, name) in exit::TABLE {
        assert_eq!(exit::describe(i32::from(c)), name);
        let of_a_process = c != exit::OK && c != exit::VERDICT_FAILED;
        assert_eq!(exit::is_process_code(i32::from(c)), of_a_process, "{c}");
        assert_eq!(
            exit::launcher_code(i32::from(c)),
            if of_a_process { c } else { exit::PEER_LOST }
        );
    }
    // Codes outside the table are a process that died.
    for c in [1, 10, 101, 129, 131, 255, -1] {
        assert!(!exit::is_process_code(c), "{c}");
        assert_eq!(exit::launcher_code(c), exit::PEER_LOST);
    }
}
