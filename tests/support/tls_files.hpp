#pragma once
/// @file
/// Certificates for TLS tests, made by the `openssl` command (Debian's openssl package) in a
/// test's own directory: a CA, a server certificate for 127.0.0.1 and localhost, client
/// certificates signed by that CA, and a second, untrusted ("rogue") CA with a client of its own.
/// EC P-256 keys, valid for two days.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>

namespace cep::test {

class TlsFiles {
 public:
  /// Makes the CA and the server certificate in `dir` (created if missing). Throws
  /// std::runtime_error naming the openssl command that failed.
  explicit TlsFiles(std::filesystem::path dir) : dir_(std::move(dir)) {
    std::filesystem::create_directories(dir_);
    makeCa("ca", "CEP test CA");
    makeCa("rogue_ca", "Rogue CA");
    write("server.ext",
          "basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth\n"
          "subjectAltName=IP:127.0.0.1,DNS:localhost\n");
    write("client.ext", "basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=clientAuth\n");
    makeSigned("server", "127.0.0.1", "ca", "server.ext", 2);
  }

  /// A client certificate "<name>.pem" / "<name>.key" with common name `cn`, signed by the CA
  /// (or by the rogue CA).
  void makeClient(const std::string& name, const std::string& cn, bool rogue = false) {
    makeSigned(name, cn, rogue ? "rogue_ca" : "ca", "client.ext", ++serial_);
  }

  std::filesystem::path ca() const { return dir_ / "ca.pem"; }
  std::filesystem::path serverCert() const { return dir_ / "server.pem"; }
  std::filesystem::path serverKey() const { return dir_ / "server.key"; }
  std::filesystem::path cert(const std::string& name) const { return dir_ / (name + ".pem"); }
  std::filesystem::path key(const std::string& name) const { return dir_ / (name + ".key"); }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  void run(const std::string& args) const {
    const std::string command = "openssl " + args + " > '" + (dir_ / "openssl.log").string() + "' 2>&1";
    if (std::system(command.c_str()) != 0) {
      std::ifstream log(dir_ / "openssl.log");
      const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
      throw std::runtime_error("failed: " + command + "\n" + text);
    }
  }
  std::string at(const std::string& file) const { return "'" + (dir_ / file).string() + "'"; }
  void write(const std::string& file, const std::string& text) const { std::ofstream(dir_ / file) << text; }

  void makeCa(const std::string& name, const std::string& cn) const {
    run("req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 -subj '/CN=" + cn + "'" +
        " -addext basicConstraints=critical,CA:TRUE -addext keyUsage=critical,keyCertSign,cRLSign -keyout " +
        at(name + ".key") + " -out " + at(name + ".pem"));
  }
  void makeSigned(const std::string& name, const std::string& cn, const std::string& ca, const std::string& ext,
                  int serial) const {
    run("req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -subj '/CN=" + cn + "' -keyout " +
        at(name + ".key") + " -out " + at(name + ".csr"));
    run("x509 -req -days 2 -set_serial " + std::to_string(serial) + " -in " + at(name + ".csr") + " -CA " +
        at(ca + ".pem") + " -CAkey " + at(ca + ".key") + " -extfile " + at(ext) + " -out " + at(name + ".pem"));
  }

  std::filesystem::path dir_;
  int serial_ = 100;
};

}  // namespace cep::test
